"""Re-exports a neural policy file through learning_to_fly.export_mlp (as PyTorch-style layers),
the way a Python user writes a policy for the autopilot. Usage: export_network.py IN OUT"""

import sys

import learning_to_fly as ltf


def main():
    source, out = sys.argv[1], sys.argv[2]
    net = ltf.load_mlp_layers(source)
    ltf.export_mlp(
        out,
        net["layers"],
        observation=net["observation"],
        hidden_activation=net["hidden_activation"],
        output_activation=net["output_activation"],
        provenance={"algorithm": f"re-export of {source}"},
    )
    print(f"exported {out}")


if __name__ == "__main__":
    main()
