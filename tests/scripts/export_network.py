"""Re-exports a neural policy file through learning_to_fly.export_mlp (as PyTorch-style layers),
the way a Python user writes a policy for the autopilot.

Usage: export_network.py IN OUT [--with-next W]. With --with-next the network also reads the
next target (``next_dx_m``, ``next_dy_m``), weighted W times its ``dx_m``, ``dy_m`` columns: a
continuous policy that depends on the look-ahead, to check it is fed identically everywhere."""

import argparse

import numpy as np

import learning_to_fly as ltf


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("source")
    parser.add_argument("out")
    parser.add_argument("--with-next", type=float)
    args = parser.parse_args()
    net = ltf.load_mlp_layers(args.source)
    layers, observation = net["layers"], list(net["observation"])
    if args.with_next is not None:
        (w1, b1), rest = layers[0], layers[1:]
        dx, dy = observation.index("dx_m"), observation.index("dy_m")
        extra = args.with_next * w1[:, [dx, dy]]
        layers = [(np.hstack([w1, extra]), b1), *rest]
        observation += ["next_dx_m", "next_dy_m"]
    ltf.export_mlp(
        args.out,
        layers,
        observation=observation,
        hidden_activation=net["hidden_activation"],
        output_activation=net["output_activation"],
        provenance={"algorithm": f"re-export of {args.source}"},
    )
    print(f"exported {args.out}")


if __name__ == "__main__":
    main()
