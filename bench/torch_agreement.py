#!/usr/bin/env python3
"""Checks that PyTorch autograd on bench/torch_idm.py's step gives traad's step Jacobian.

Usage: python3 bench/torch_agreement.py <dir with peers_state.csv and peers_jacobian.csv>
                                        [--golden DIR]
(written by tests/peers/peers.test.cpp). Exit 0 on agreement to 1e-12 relative, 1 on
disagreement, 77 (CTest's skip code) when PyTorch is not installed. `--golden DIR` also writes
the state and PyTorch's Jacobian to DIR/torch_state.csv and DIR/torch_jacobian.csv, the golden
files tests/peers/ checks traad against where PyTorch is not installed (tests/peers/golden/).
"""
import pathlib
import sys

try:
    import torch
except ImportError:
    print("PyTorch is not installed (python3-torch; `make bench` installs it): skipped")
    sys.exit(77)

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from torch_idm import ring_step  # noqa: E402

torch.set_default_dtype(torch.float64)


def main() -> int:
    d = pathlib.Path(sys.argv[1])
    lines = (d / "peers_state.csv").read_text().split()
    ring_length = float(lines[0])
    q = torch.tensor([float(v) for line in lines[1:] for v in line.split(",")])
    traad_j = torch.tensor([[float(v) for v in line.split(",")] for line in (d / "peers_jacobian.csv").read_text().split()])
    torch_j = torch.autograd.functional.jacobian(lambda z: ring_step(z, ring_length), q, vectorize=True)
    err = (torch_j - traad_j).abs().max().item() / max(1.0, traad_j.abs().max().item())
    print(f"max relative difference traad vs torch.autograd Jacobian (N = {q.numel() // 2}): {err:.3e}")
    if len(sys.argv) == 4 and sys.argv[2] == "--golden":
        out = pathlib.Path(sys.argv[3])
        (out / "torch_state.csv").write_text((d / "peers_state.csv").read_text())
        (out / "torch_jacobian.csv").write_text(
            "".join(",".join(repr(float(x)) for x in row) + "\n" for row in torch_j.tolist()))
    return 0 if err <= 1e-12 else 1


if __name__ == "__main__":
    sys.exit(main())
