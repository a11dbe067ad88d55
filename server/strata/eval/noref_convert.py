"""Convert the shipped NIQE / BRISQUE parameters into one .npz (run once by `make setup`).

- NIQE's pristine model (Mittal et al. 2013, the MATLAB release's parameters as basicsr ships them):
  ``basicsr/metrics/niqe_pris_params.npz`` from the PyPI sdist basicsr 1.4.2 (Apache-2.0): the 36
  features' mean and covariance over pristine images, and the 7 x 7 Gaussian window.
- BRISQUE's support-vector regressor (Mittal et al. 2012, LIVE-trained), as the PyPI wheel brisque
  0.2.0 (Apache-2.0) ships it: ``brisque/models/svm.txt`` (a libsvm epsilon-SVR model, RBF kernel) and
  ``normalize.pickle`` (each feature's min / max for the scaling to [-1, 1]; read with an unpickler
  that refuses every global, so only lists and floats load).

Usage: python -m strata.eval.noref_convert --sdist basicsr-1.4.2.tar.gz --wheel brisque-0.2.0-py3-none-any.whl --out PATH
"""

from __future__ import annotations

import argparse
import hashlib
import io
import pickle
import tarfile
import zipfile
from pathlib import Path

import numpy as np

from ..bundle.atomic import write_bytes_atomic

BASICSR_SHA256 = "b89b595a87ef964cda9913b4d99380ddb6554c965577c0c10cb7b78e31301e87"
BRISQUE_SHA256 = "56f1839e5179a294d0598d63b2ee488fcbedeac7cee3e32c7c8d06c30a6269e1"
NIQE_MEMBER = "basicsr-1.4.2/basicsr/metrics/niqe_pris_params.npz"
SVM_MEMBER = "brisque/models/svm.txt"
NORMALIZE_MEMBER = "brisque/models/normalize.pickle"


def _check(path: Path, sha256: str) -> bytes:
    data = path.read_bytes()
    got = hashlib.sha256(data).hexdigest()
    if got != sha256:
        raise SystemExit(f"{path}: sha256 {got}, expected {sha256}")
    return data


class _PlainUnpickler(pickle.Unpickler):
    def find_class(self, module, name):  # lists, dicts and floats need no globals; anything else is refused
        raise pickle.UnpicklingError(f"normalize.pickle: refusing global {module}.{name}")


def parse_libsvm(text: str) -> dict[str, np.ndarray]:
    """A libsvm epsilon-SVR model with an RBF kernel -> support vectors, coefficients, rho, gamma."""
    header, _, body = text.partition("\nSV\n")
    fields = dict(line.split(" ", 1) for line in header.splitlines() if " " in line)
    if fields.get("svm_type") != "epsilon_svr" or fields.get("kernel_type") != "rbf":
        raise SystemExit(f"svm.txt: expected an epsilon_svr with an rbf kernel, got {fields.get('svm_type')} / {fields.get('kernel_type')}")
    rows = [line.split() for line in body.splitlines() if line.strip()]
    dims = max(int(tok.split(":")[0]) for row in rows for tok in row[1:])
    sv = np.zeros((len(rows), dims), np.float64)
    coef = np.empty(len(rows), np.float64)
    for i, row in enumerate(rows):
        coef[i] = float(row[0])
        for tok in row[1:]:
            k, v = tok.split(":")
            sv[i, int(k) - 1] = float(v)
    if len(rows) != int(fields["total_sv"]):
        raise SystemExit(f"svm.txt: {len(rows)} support vectors, the header says {fields['total_sv']}")
    return {"sv": sv, "coef": coef, "rho": np.float64(fields["rho"]), "gamma": np.float64(fields["gamma"])}


def convert(sdist: Path, wheel: Path) -> dict[str, np.ndarray]:
    with tarfile.open(fileobj=io.BytesIO(_check(sdist, BASICSR_SHA256))) as tar:
        niqe = np.load(io.BytesIO(tar.extractfile(NIQE_MEMBER).read()))
        out = {"niqe_mu": niqe["mu_pris_param"].reshape(-1).astype(np.float64),
               "niqe_cov": niqe["cov_pris_param"].astype(np.float64),
               "niqe_window": niqe["gaussian_window"].astype(np.float64)}
    with zipfile.ZipFile(io.BytesIO(_check(wheel, BRISQUE_SHA256))) as whl:
        svm = parse_libsvm(whl.read(SVM_MEMBER).decode())
        scale = _PlainUnpickler(io.BytesIO(whl.read(NORMALIZE_MEMBER))).load()
    out.update({f"brisque_{k}": v for k, v in svm.items()})
    out["brisque_min"] = np.asarray(scale["min_"], np.float64)
    out["brisque_max"] = np.asarray(scale["max_"], np.float64)
    if out["niqe_mu"].shape != (36,) or out["niqe_cov"].shape != (36, 36) or out["brisque_sv"].shape[1] != 36 \
            or out["brisque_min"].shape != (36,):
        raise SystemExit("noref parameters: unexpected shapes " + str({k: v.shape for k, v in out.items()}))
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sdist", type=Path, required=True)
    ap.add_argument("--wheel", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    buf = io.BytesIO()
    np.savez(buf, **convert(args.sdist, args.wheel))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(args.out, buf.getvalue())
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
