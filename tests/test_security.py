"""Untrusted files: nothing that glyphvec loads can run code (issue 6)."""
import io
import pickle
import zipfile

import numpy as np
import pytest
import torch

from conftest import cli_run as run
from glyphvec.errors import GlyphvecError


class Evil:
    """Unpickling this would create a file: the proof that code ran."""
    def __init__(self, target):
        self.target = target

    def __reduce__(self):
        return (open, (self.target, "w"))


def test_malicious_resume_state_is_refused(tiny_data, tmp_path):
    from conftest import tiny_train
    run_dir = tmp_path / "r"
    assert tiny_train(tiny_data, run_dir, 2).exit_code == 0
    proof = tmp_path / "pwned"
    torch.save({"step": 1, "weights_sha256": "x", "evil": Evil(str(proof))},
               run_dir / "resume.pt")  # torch.save pickles the object
    r = tiny_train(tiny_data, run_dir, 4, "--resume")
    assert r.exit_code == 1 and "resume.pt" in r.output and "Traceback" not in r.output
    assert not proof.exists()
    # a run folder whose config is not ours: one line, no traceback
    (run_dir / "config.json").write_text("{}")
    r = run("-q", "train", "--data", tiny_data, "--out", run_dir, "--steps", 2, "--resume")
    assert r.exit_code == 1 and "config.json" in r.output and "Traceback" not in r.output


def test_index_with_a_pickled_array_is_refused(tmp_path):
    from glyphvec.apps.library import Library
    proof = tmp_path / "pwned"
    buf = io.BytesIO()
    np.savez(buf, vectors=np.array([Evil(str(proof))], dtype=object),
             letter=np.zeros(1, np.int32), face=np.zeros(1, np.int32),
             meta=np.frombuffer(b'{"format": "glyphvec-index/1"}', np.uint8))
    p = tmp_path / "evil.gvidx"
    p.write_bytes(buf.getvalue())
    with pytest.raises(GlyphvecError, match="evil.gvidx"):
        Library.load(p)
    assert not proof.exists()


def test_model_file_is_data_only(tmp_path):
    """A pickle renamed to .safetensors is not loaded as a model."""
    from glyphvec.model.network import load_weights
    proof = tmp_path / "pwned"
    p = tmp_path / "evil.safetensors"
    p.write_bytes(pickle.dumps(Evil(str(proof))))
    with pytest.raises(GlyphvecError, match="not a glyphvec model"):
        load_weights(p)
    z = tmp_path / "evil-zip.safetensors"  # a torch.save zip under the model's name
    torch.save({"evil": Evil(str(proof))}, z)
    assert zipfile.is_zipfile(z)
    with pytest.raises(GlyphvecError):
        load_weights(z)
    assert not proof.exists()
