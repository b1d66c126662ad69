"""The package's layers (docs/design.md): no module imports a higher layer, model and output
do not import each other, and inference imports nothing of training."""
from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parent.parent / "glyphvec"

#: lower number: lower layer
RANK = {"errors": 0, "files": 0, "constants": 0, "geometry": 1, "inputs": 2, "model": 3,
        "output": 3, "apps": 4, "cli": 5}
TRAINING = {"glyphvec.model.training", "glyphvec.model.classifier", "glyphvec.model.loop",
            "glyphvec.model.checkpoint", "glyphvec.model.runlog", "glyphvec.model.signals",
            "glyphvec.model.losses", "glyphvec.model.augment"}


def _imports() -> list[tuple[str, str]]:
    """(importing module, imported glyphvec module) for every import in the package."""
    pairs = []
    for f in PKG.rglob("*.py"):
        mod = ".".join(f.relative_to(PKG.parent).with_suffix("").parts).removesuffix(".__init__")
        for node in ast.walk(ast.parse(f.read_text("utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                if node.module == "glyphvec":
                    pairs += [(mod, f"glyphvec.{a.name}") for a in node.names]
                elif node.module.startswith("glyphvec."):
                    pairs.append((mod, node.module))
                    pairs += [(mod, f"{node.module}.{a.name}") for a in node.names
                              if (PKG.parent / f"{node.module}.{a.name}".replace(".", "/")
                                  ).with_suffix(".py").exists()]
            elif isinstance(node, ast.ImportFrom) and node.level:
                pairs.append((mod, "relative"))
            elif isinstance(node, ast.Import):
                pairs += [(mod, a.name) for a in node.names if a.name.startswith("glyphvec")]
    return pairs


def _layer(mod: str) -> str:
    return mod.split(".")[1]


def test_no_module_imports_a_higher_layer():
    bad = [(a, b) for a, b in _imports() if b != "relative" and b != "glyphvec"
           and RANK[_layer(b)] > RANK[_layer(a)]]
    assert not bad, bad
    assert not [a for a, b in _imports() if b == "relative"], "relative imports"


def test_model_and_output_do_not_import_each_other():
    bad = [(a, b) for a, b in _imports() if {_layer(a), _layer(b)} == {"model", "output"}]
    assert not bad, bad


def test_inference_imports_nothing_of_training():
    bad = [(a, b) for a, b in _imports() if b in TRAINING and a not in TRAINING
           and a not in ("glyphvec.cli.train",)]
    assert not bad, bad


def test_the_check_sees_the_imports():
    pairs = _imports()
    assert ("glyphvec.apps.vectorize", "glyphvec.apps.refine") in pairs
    assert ("glyphvec.model.training", "glyphvec.model.loop") in pairs
