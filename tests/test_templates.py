import string

import numpy as np
import pytest

from glyphvec.errors import GlyphvecError

from glyphvec.inputs.fonts import FontSource
from glyphvec.inputs.canvas import place
from glyphvec.model.templates import (fit_template, letter_templates, load_templates,
                                template_error)


def test_shipped_templates_have_the_design_topology():
    ts = load_templates()
    letters = letter_templates()
    assert set(letters) == set(string.ascii_uppercase)
    for ch, t in letters.items():
        loops = {"B": 3, "A": 2, "D": 2, "O": 2, "P": 2, "Q": 2, "R": 2}.get(ch, 1)
        assert t.topology.loop_sizes == (15,) + (4,) * (loops - 1), ch
        assert np.all((t.curves.points >= 0) & (t.curves.points <= 1))
    for n in (1, 2, 3):
        assert ts[f"simple-{n}"].topology.n_loops == n


def test_fit_any_character_and_topology(quad_font, box_font):
    g = FontSource(quad_font).glyph("D")
    _, oc = place(g.outline)
    t = fit_template(oc, (8, 5), "my-D", "D", {})
    assert t.topology.loop_sizes == (8, 5)
    assert template_error(t, oc) * 128 < 1.0
    # corners of a box land on on-curve points, so a 4-curve box is exact
    _, box = place(FontSource(box_font).glyph("A").outline)
    tb = fit_template(box, (4,), "box", "A", {})
    assert template_error(tb, box) * 128 < 0.05
    with pytest.raises(GlyphvecError, match="contours"):
        fit_template(box, (4, 4), "x", "A", {})


def test_template_json_round_trip(tmp_path):
    from glyphvec.model.templates import Template, save_template
    t = letter_templates()["B"]
    p = save_template(t, tmp_path)
    back = load_templates(tmp_path)["B"]
    assert back.topology == t.topology
    assert np.allclose(back.curves.points, t.curves.points, atol=1e-5)
    assert isinstance(back, Template) and p.name == "U+0042.json"
