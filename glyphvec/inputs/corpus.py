"""The training corpus: which fonts, and how to fetch them from the package registries.

The manifests in ``glyphvec/data/corpus/`` are copies of ``shared/corpus/``:

* ``debian-packages.txt``: Debian font packages holding the training faces;
* ``debian-faces.tsv``: the faces to take from them (package, file inside the package,
  face index, family, style, class) -- only these, nothing else from the packages;
* ``pypi-fontpkg.txt``: PyPI ``fontpkg-*`` wheels whose ``<module>/files/`` are taken whole.

Fonts outside these lists are kept aside to measure generalisation to unseen families.

``fetch`` downloads the ``.deb`` files with ``apt-get download`` and unpacks them with
``dpkg-deb -x`` into ``DEST/debian/`` (so the paths of ``debian-faces.tsv`` hold as they are
under that root, no root rights are needed and the system's own fonts are untouched), and
downloads the wheels with ``pip download --no-deps`` and unzips them into ``DEST/pypi/``.
Each package is fetched once; an interrupted fetch is resumed by running it again.
"""
from __future__ import annotations

import csv
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from glyphvec.constants import FONT_SUFFIXES



@dataclass(frozen=True)
class FaceEntry:
    package: str
    file: str
    face_index: int
    family: str
    style: str
    cls: str


def _manifest(name: str) -> str:
    return resources.files("glyphvec").joinpath("data/corpus", name).read_text("utf-8")


def _names(text: str) -> list[str]:
    return [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]


def debian_packages() -> list[str]:
    return _names(_manifest("debian-packages.txt"))


def pypi_packages() -> list[str]:
    return _names(_manifest("pypi-fontpkg.txt"))


def debian_faces() -> list[FaceEntry]:
    rows = csv.DictReader(_manifest("debian-faces.tsv").splitlines(), delimiter="\t")
    return [FaceEntry(r["package"], r["file"], int(r["face_index"]), r["family"], r["style"],
                      r["class"]) for r in rows]


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def fetch(dest: Path, debian: bool = True, pypi: bool = True) -> dict:
    """Download and unpack the corpus under ``dest``; returns counts of what was done."""
    dest = Path(dest)
    summary = {"debian_ok": 0, "debian_failed": [], "pypi_ok": 0, "pypi_failed": []}
    if debian:
        root = dest / "debian"
        done_dir = dest / ".done" / "debian"
        done_dir.mkdir(parents=True, exist_ok=True)
        root.mkdir(parents=True, exist_ok=True)
        pkgs = debian_packages()
        for i, pkg in enumerate(pkgs, 1):
            if (done_dir / pkg).exists():
                summary["debian_ok"] += 1
                continue
            _log(f"[{i}/{len(pkgs)}] apt-get download {pkg}")
            with tempfile.TemporaryDirectory() as tmp:
                r = subprocess.run(["apt-get", "download", pkg], cwd=tmp,
                                   capture_output=True, text=True)
                debs = list(Path(tmp).glob("*.deb"))
                if r.returncode != 0 or not debs:
                    summary["debian_failed"].append(pkg)
                    _log(f"  failed: {r.stderr.strip().splitlines()[-1:] or r.returncode}")
                    continue
                for deb in debs:
                    subprocess.run(["dpkg-deb", "-x", str(deb), str(root)], check=True)
            (done_dir / pkg).touch()
            summary["debian_ok"] += 1
    if pypi:
        root = dest / "pypi"
        done_dir = dest / ".done" / "pypi"
        done_dir.mkdir(parents=True, exist_ok=True)
        pkgs = pypi_packages()
        for i, pkg in enumerate(pkgs, 1):
            if (done_dir / pkg).exists():
                summary["pypi_ok"] += 1
                continue
            _log(f"[{i}/{len(pkgs)}] pip download {pkg}")
            with tempfile.TemporaryDirectory() as tmp:
                r = subprocess.run([sys.executable, "-m", "pip", "download", "--no-deps",
                                    "--only-binary=:all:", "-d", tmp, pkg],
                                   capture_output=True, text=True)
                wheels = list(Path(tmp).glob("*.whl"))
                if r.returncode != 0 or not wheels:
                    summary["pypi_failed"].append(pkg)
                    _log(f"  failed: {r.stderr.strip().splitlines()[-1:] or r.returncode}")
                    continue
                for whl in wheels:
                    with zipfile.ZipFile(whl) as zf:
                        for member in zf.namelist():
                            parts = Path(member).parts
                            if len(parts) >= 3 and parts[1] == "files" and \
                                    member.lower().endswith(FONT_SUFFIXES) and \
                                    ".." not in parts:
                                target = root / pkg / Path(*parts[2:])
                                target.parent.mkdir(parents=True, exist_ok=True)
                                target.write_bytes(zf.read(member))
            (done_dir / pkg).touch()
            summary["pypi_ok"] += 1
    return summary


def corpus_files(dest: Path) -> list[tuple[Path, int | None, FaceEntry | None]]:
    """The font files of a fetched corpus: (path, face index or None for all, entry)."""
    dest = Path(dest)
    out: list[tuple[Path, int | None, FaceEntry | None]] = []
    for e in debian_faces():
        p = dest / "debian" / e.file
        if p.exists():
            out.append((p, e.face_index, e))
    pypi = dest / "pypi"
    if pypi.is_dir():
        for p in sorted(pypi.rglob("*")):
            if p.suffix.lower() in FONT_SUFFIXES:
                out.append((p, None, None))
    return out


if __name__ == "__main__":  # python -m glyphvec.corpus DEST
    print(fetch(Path(sys.argv[1])))
