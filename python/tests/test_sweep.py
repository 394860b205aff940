"""A tiny Ray Tune sweep on a local Ray: every trial reports, the table and the best config
are written, and the best config is one the trainer reads."""

import csv
import pathlib
import subprocess
import sys
import tempfile
import tomllib

import learning_to_fly as ltf

SWEEP = pathlib.Path(__file__).resolve().parents[1] / "examples" / "sweep.py"


def test_a_tiny_sweep_on_local_ray(tmp_path):
    # Ray's session folder holds unix sockets, whose paths must stay short.
    with tempfile.TemporaryDirectory(prefix="ray-") as ray_dir:
        out = subprocess.run(
            [sys.executable, str(SWEEP), "--algorithm", "qlearn", "--tiny", "--seeds", "1", "2",
             "--out", str(tmp_path), "--ray-temp-dir", ray_dir],
            capture_output=True, text=True, timeout=600,
        )
    assert out.returncode == 0, out.stdout + out.stderr
    with open(tmp_path / "results.csv", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    # 2 alphas x 2 gammas x 2 seeds.
    assert len(rows) == 8, rows
    assert {(r["qlearn.alpha"], r["qlearn.gamma"], r["seed"]) for r in rows} == {
        (a, g, s) for a in ("0.1", "0.3") for g in ("0.9", "0.95") for s in ("1", "2")}
    hits = [float(r["mean_validation_hits"]) for r in rows]
    assert hits == sorted(hits, reverse=True)
    best = tomllib.loads((tmp_path / "best.toml").read_text())
    assert best["qlearn"]["episodes"] == 20 and best["qlearn"]["seed"] in (1, 2)
    # The trainer takes the best config as it is, and retrains the best policy bit for bit.
    again = ltf.train("qlearn", tmp_path / "best.toml")
    assert again["mean_validation_hits"] == hits[0]
    numbers = again["policy_file"].split('"provenance"')[0]
    assert numbers == (tmp_path / "best.json").read_text().split('"provenance"')[0]
