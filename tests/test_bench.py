"""bench/ scripts whose figures the docs quote: their arithmetic on small made-up inputs."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parent.parent / "bench"


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def result(faces: dict[str, dict[str, tuple[float, float]]]) -> dict:
    return {"fonts": [{"file": f"/fonts/{name}", "face": 0, "location": {},
                       "glyphs": {c: {"chamfer_px": px, "iou": iou} for c, (px, iou) in g.items()}}
                      for name, g in faces.items()]}


def test_compare_eval_counts_the_same_glyphs_and_leaves_out_the_first_runs_worst():
    ce = load("compare_eval")
    base = result({"good.ttf": {"A": (0.5, 0.96), "B": (1.0, 0.90)},
                   "bad.ttf": {"A": (4.0, 0.30), "B": (6.0, 0.20)},
                   "gone.ttf": {"A": (0.1, 0.99)}})          # not in the candidate
    cand = result({"good.ttf": {"A": (0.4, 0.97), "B": (1.2, 0.89), "C": (9.0, 0.1)},
                   "bad.ttf": {"A": (3.0, 0.40), "B": (6.0, 0.20)}})
    r = ce.compare(base, cand, worst=1)
    assert (r["faces"], r["glyphs"]) == (2, 4)                # C and gone.ttf are not shared
    assert r["base"]["mean_px"] == pytest.approx((0.5 + 1.0 + 4.0 + 6.0) / 4)
    assert r["cand"]["mean_px"] == pytest.approx((0.4 + 1.2 + 3.0 + 6.0) / 4)
    assert r["base"]["median_px"] == pytest.approx(2.5)
    assert r["base"]["within_075"] == pytest.approx(0.25)
    assert r["cand"]["iou_095"] == pytest.approx(0.25)
    # the first run's worst face is left out of both, whatever the second makes of it
    assert r["left_out"] == ["bad.ttf"]
    assert r["base"]["kept_px"] == pytest.approx(0.75)
    assert r["cand"]["kept_px"] == pytest.approx(0.8)
    assert r["cand"]["kept_iou"] == pytest.approx(0.93)
    assert (r["glyphs_better"], r["glyphs_worse"]) == (2, 1)  # bad.ttf's B is level
    assert (r["faces_better"], r["faces_worse"]) == (1, 1)
    assert r["moves"][0][1] == "bad.ttf" and r["moves"][-1][1] == "good.ttf"


def test_compare_repair_matches_rows_and_drops_the_most_worse():
    cr = load("compare_repair")

    def rows(values):
        return [{"face": "/f/A.ttf", "letter": c, "condition": cond, "glyphvec repair": v}
                for (c, cond), v in values.items()]
    base = rows({("A", "clean"): 0.10, ("B", "clean"): 0.20, ("C", "clean"): 0.30,
                 ("A", "cut"): 1.00})
    cand = rows({("A", "clean"): 0.10, ("B", "clean"): 0.10, ("C", "clean"): 0.90,
                 ("A", "cut"): 0.50, ("B", "cut"): 9.0})          # B cut: not in the base
    r = cr.compare(base, cand, by=0.005, drop=1)
    assert list(r) == ["clean", "cut"]
    c = r["clean"]
    assert c["n"] == 3 and (c["better"], c["worse"]) == (1, 1)   # A is level
    assert c["diff"] == pytest.approx((0.0 - 0.1 + 0.6) / 3)
    assert c["diff_kept"] == pytest.approx((0.0 - 0.1) / 2)      # without C, most worse
    assert c["most_worse"] == [("/f/A.ttf", "C", 0.30, 0.90)]
    assert r["cut"]["n"] == 1 and r["cut"]["diff"] == pytest.approx(-0.5)


def test_face_sheet_counts_contours_against_template_loops():
    from types import SimpleNamespace as NS
    fs = load("face_sheet")
    topologies = {"A": NS(n_loops=2), "I": NS(n_loops=1)}
    samples = [NS(char="A", outline=NS(contours=[0, 1, 2, 3])),   # ruled lines: 4 contours
               NS(char="I", outline=NS(contours=[0]))]
    assert fs.contour_counts(samples, topologies) == (2.5, 1.5, 1)


def test_target_gap_is_what_the_other_faces_need_for_the_mean():
    tg = load("target_gap")
    res = result({"good.ttf": {"A": (0.5, 0.96), "B": (0.7, 0.94)},
                  "fair.ttf": {"A": (1.0, 0.90), "B": (1.0, 0.92)},
                  "bad.ttf": {"A": (4.0, 0.30), "B": (6.0, 0.50)}})
    r0, r1, r2 = tg.gap(res, px=1.0, iou=0.9, worst=[0, 1, 2, 3])   # 3: nothing left
    assert r0["need_px"] == pytest.approx(1.0) and r0["rest_px"] == pytest.approx(13.2 / 6)
    # bad.ttf kept: the other 4 glyphs carry 6 - 10 = -4 px: out of reach
    assert r1["held"] == ["bad.ttf"] and r1["glyphs_rest"] == 4
    assert r1["need_px"] == pytest.approx(-1.0)
    assert r1["need_iou"] == pytest.approx((5.4 - 0.8) / 4)
    assert r1["rest_iou"] == pytest.approx(0.93)
    assert r2["held"] == ["bad.ttf", "fair.ttf"] and r2["need_px"] == pytest.approx(-3.0)
    by_iou = tg.gap(res, px=1.0, iou=0.9, worst=[1], by="iou")[0]
    assert by_iou["held"] == ["bad.ttf"]


def test_ceiling_splits_faces_by_contours_against_loops_and_averages_over_glyphs():
    ce = load("ceiling")

    def row(contours, loops, one, kept, area=1.0):
        return {"contours": contours, "loops": loops, "area": area,
                "one": {"chamfer_px": one[0], "iou": one[1]},
                "kept": {"chamfer_px": kept[0], "iou": kept[1]}}
    faces = [("hollow.ttf", [row(4, 2, (2.0, 0.3), (1.5, 0.4), 1.2),
                             row(2, 1, (3.0, 0.5), (2.5, 0.5), 0.9)]),
             ("plain.ttf", [row(2, 2, (0.4, 0.96), (0.1, 0.99))])]
    text = ce.summary(faces)
    assert "| hollow.ttf | 3.00 / 1.50 | 1.050 | 2.500 / 0.4000 | 2.000 / 0.4500 |" in text
    assert "| all | 3 | 1.800 / 0.5867 | 1.367 / 0.6300 |" in text
    assert "| faces with more contours than loops | 2 | 2.500 / 0.4000 | 2.000 / 0.4500 |" in text
    assert "| the other faces | 1 | 0.400 / 0.9600 | 0.100 / 0.9900 |" in text


def test_ceiling_refines_the_network_loops_without_changing_them(box_font):
    from glyphvec.apps.predict import Predictor
    from glyphvec.inputs.fonts import FontSource
    ce = load("ceiling")
    pred = Predictor(None, "cpu")
    rows = ce.face_scores(pred, FontSource(box_font), steps=60)
    by = {r["char"]: r for r in rows}
    assert set(by) == {"A", "B", "C", "I"}          # E is empty
    for ch, r in by.items():
        assert r["loops"] == pred.topologies[ch].n_loops
        assert r["contours"] == 1
        # fitted to the exact outline, the same loops come closer than the network put them
        assert r["kept"]["chamfer_px"] < r["one"]["chamfer_px"], ch
    # a box as "I", which its template fits: one pass fills about the box's area
    assert abs(by["I"]["area"] - 1) < 0.1


def test_clean_lists_each_glyph_with_a_problem_only_when_asked(box_font, monkeypatch, capsys):
    cl = load("clean")
    # every glyph written with more than one contour (A's and B's templates have counters)
    # made to fail the check; the others as the check finds them (the check itself is
    # tested in test_structure.py)
    real = cl.problems
    monkeypatch.setattr(cl, "problems", lambda o: ["made up"] if len(o.contours) > 1
                        else real(o))
    for flag in ([], ["--problems"]):
        monkeypatch.setattr("sys.argv", ["clean.py", str(box_font), "--outputs", "network",
                                         *flag])
        cl.run()
        out, err = capsys.readouterr()
        listed = [line for line in err.splitlines() if line.startswith("network: ")]
        row = next(line for line in out.splitlines() if line.startswith("| network |"))
        n = int(next(line for line in out.splitlines() if "glyphs;" in line)
                .split(" faces, ")[1].split(" glyphs")[0])
        share = float(row.split("|")[2].strip().rstrip(" %"))
        if not flag:
            assert listed == []
        else:
            assert listed and round(100 * (n - len(listed)) / n, 1) == share  # one a glyph
            assert all(line.startswith(f"network: {box_font.name} ") for line in listed)


def test_fold_share_measures_what_the_fold_loss_penalises():
    import torch
    from glyphvec.model import losses
    fs = load("fold_share")
    rng = np.random.default_rng(3)
    seg = rng.uniform(0, 1, (40, 3, 2))
    seg[0, 2] = seg[0, 0]  # a curve with no chord
    seg[1, 1] = 0.5 * (seg[1, 0] + seg[1, 2])  # a straight one
    back = fs.backward_px(seg)
    assert back[1] == 0 and (back >= 0).all() and (back > 1).any()
    want = losses.fold_loss(torch.tensor(seg)[None], torch.ones(1, 40, dtype=torch.bool), 128)
    assert np.mean(back ** 2) == pytest.approx(want.item(), rel=1e-9)
    text = fs.summary({"network": np.array([0.0, 0.04, 0.5, 2.0]), "refined": np.zeros(4)})
    assert "| network | 4 | 2 | 1 | 0.635 |" in text
    assert "| refined | 4 | 0 | 0 | 0.000 |" in text
