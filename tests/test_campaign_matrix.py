"""Campaign files and their expansion: axes, zips, cases, blocks, exclusions, repeats, resources,
validation errors (one line, naming the case and key, exit 2, nothing written), idempotency."""
from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from hpc_sphdem.campaign.errors import CampaignError
from hpc_sphdem.campaign.matrix import expand
from hpc_sphdem.campaign.spec import format_time, load_campaign, parse_time
from test_campaign_support import campaign_cli

BASE = {"scene": "couette", "resolution": {"n": 10}, "time": {"t_end": 0.01}}


def camp(**kw):
    d = {"campaign": "t", "base": BASE}
    d.update(kw)
    return load_campaign(d)


def test_axes_are_crossed_and_zips_advance_together():
    e = expand(camp(axes={"params.U": [1e-5, 2e-5, 3e-5]},
                    zip=[{"params.aspect": [1.0, 2.0], "sph.cfl": [0.2, 0.1]}]))
    got = [(j.case["params.U"], j.case["params.aspect"], j.case["sph.cfl"]) for j in e.jobs]
    assert got == [(u, a, c) for u in (1e-5, 2e-5, 3e-5) for a, c in ((1.0, 0.2), (2.0, 0.1))]
    assert len({j.id for j in e.jobs}) == 6
    assert all(j.scene["params"]["U"] == j.case["params.U"] for j in e.jobs)


def test_cases_blocks_set_exclude_repeats():
    c = load_campaign({
        "campaign": "t", "base": BASE, "set": {"fluid.nu": 2e-6},
        "blocks": [
            {"name": "a", "axes": {"params.U": [1e-5, 2e-5]},
             "cases": [{"params.aspect": 1.0, "label": "square"}, {"params.aspect": 2.0}],
             "exclude": [{"params.U": 2e-5, "params.aspect": 2.0}]},
            {"name": "b", "set": {"scene": "poiseuille", "params": {"F": 1e-4}},
             "cases": [{"params.aspect": 3.0}]},
        ],
        "exclude": [{"params.U": [3e-5, 1e-5], "params.aspect": 1.0}],
    })
    e = expand(c)
    assert [(j.block, j.scene["scene"]) for j in e.jobs] == [("a", "couette"), ("a", "couette"), ("b", "poiseuille")]
    assert e.excluded == 2
    assert all(j.scene["fluid"]["nu"] == 2e-6 for j in e.jobs)
    assert e.jobs[1].label == "square"


def test_repeats_set_seeds_and_duplicates_merge():
    base = {"scene": "couette_suspension", "params": {"phi": 0.2}}
    e = expand(load_campaign({"campaign": "r", "base": base, "axes": {"params.Re_p": [0.15, 0.3]},
                              "repeats": {"count": 3, "base_seed": 7}}))
    assert [j.scene["params"]["seed"] for j in e.jobs] == [7, 8, 9, 7, 8, 9]
    assert [j.repeat for j in e.jobs] == [0, 1, 2, 0, 1, 2]
    e = expand(load_campaign({"campaign": "r", "base": base,
                              "cases": [{"params.Re_p": 0.3}, {"params.Re_p": 0.30}]}))
    assert len(e.jobs) == 1 and len(e.duplicates) == 1


def test_resources_defaults_rules_and_case_overrides():
    e = expand(camp(axes={"params.U": [1e-5, 2e-5]},
                    cases=[{"params.aspect": 1.0}, {"params.aspect": 2.0, "resources": {"gpus": 1}}],
                    resources={"ranks": 2, "time": "1:30:00",
                               "rules": [{"match": {"params.U": 2e-5}, "set": {"ranks": 4, "time": 90}}]}))
    r = {(j.case["params.U"], j.case["params.aspect"]): j.resources for j in e.jobs}
    assert r[(1e-5, 1.0)] == {"ranks": 2, "threads": 1, "gpus": 0, "nodes": 1, "time": 5400,
                              "partition": None, "mem": None}
    assert r[(2e-5, 1.0)]["ranks"] == 4 and r[(2e-5, 1.0)]["time"] == 5400
    assert r[(2e-5, 2.0)]["gpus"] == 1


@pytest.mark.parametrize("text,seconds", [(30, 1800), ("30", 1800), ("05:30", 330), ("01:00:00", 3600),
                                          ("2-00", 172800), ("1-02:03", 93780), ("1-02:03:04", 93784)])
def test_slurm_time_formats(text, seconds):
    assert parse_time(text) == seconds
    assert parse_time(format_time(seconds)) == seconds


def _write(tmp_path, d) -> Path:
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def test_bad_case_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys):
    p = _write(tmp_path, {"campaign": "bad", "base": BASE,
                          "axes": {"params.U": [1e-5, -1.0], "params.aspect": [1.0]}})
    root = tmp_path / "jobs"
    assert campaign_cli("campaign", "expand", p, "--jobs-root", root) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "case 2 (U=-1 aspect=1)" in err and "params.U" in err
    assert not root.exists()


@pytest.mark.parametrize("doc,needle", [
    ({"campaign": "x", "base": BASE, "axes": {"params.nope": [1]}}, "params.nope"),
    ({"campaign": "x", "base": BASE, "axes": {"params.U": []}}, "axes.params.U"),
    ({"campaign": "x", "base": BASE, "zip": [{"params.U": [1e-5], "sph.cfl": [0.1, 0.2]}]}, "equal lengths"),
    ({"campaign": "x", "base": BASE, "cases": [{"label": "only"}]}, "assigns no scene key"),
    ({"campaign": "x", "base": BASE, "resources": {"ranks": 0}}, "resources.ranks"),
    ({"campaign": "x", "base": BASE, "resources": {"time": "soon"}}, "resources.time"),
    ({"campaign": "x", "base": BASE, "colour": 1}, "colour: unknown campaign key"),
    ({"campaign": "x y", "base": BASE}, "campaign:"),
    ({"campaign": "x", "base": BASE, "axes": {"params.U": [1e-5]}, "blocks": [{"cases": [{"a": 1}]}]}, "either blocks"),
    ({"campaign": "x"}, "base: required"),
])
def test_malformed_campaigns_name_the_key(tmp_path, capsys, doc, needle):
    p = _write(tmp_path, doc)
    assert campaign_cli("campaign", "expand", p, "--jobs-root", tmp_path / "jobs") == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1, err


def test_expand_twice_changes_nothing(tmp_path, capsys):
    p = _write(tmp_path, {"campaign": "idem", "base": BASE, "axes": {"params.U": [1e-5, 2e-5]}})
    root = tmp_path / "jobs"
    assert campaign_cli("campaign", "expand", p, "--jobs-root", root) == 0

    def snapshot():
        return {str(f.relative_to(root)): (f.read_bytes(), f.stat().st_mtime_ns)
                for f in sorted(root.rglob("*")) if f.is_file()}
    before = snapshot()
    assert campaign_cli("campaign", "expand", p, "--jobs-root", root) == 0
    assert snapshot() == before
    assert "0 new, 0 updated, 2 unchanged" in capsys.readouterr().out
    idx = json.loads((root / "idem" / "index.json").read_text())
    assert len(idx["jobs"]) == 2
    assert {j["id"] for j in idx["jobs"]} == {d.name for d in (root / "idem").iterdir()
                                              if (d / "job.json").exists()}
    for j in idx["jobs"]:
        d = root / "idem" / j["id"]
        assert yaml.safe_load((d / "scene.yaml").read_text())["params"]["U"] == j["case"]["params.U"]
        assert json.loads((d / "state.json").read_text())["state"] == "pending"
        from hpc_sphdem.config import resolve_scene, scene_hash
        assert scene_hash(resolve_scene(yaml.safe_load((d / "scene.yaml").read_text()))) == j["hash"]


def test_changed_campaign_keeps_old_folders(tmp_path, capsys):
    root = tmp_path / "jobs"
    p = _write(tmp_path, {"campaign": "grow", "base": BASE, "axes": {"params.U": [1e-5]}})
    assert campaign_cli("campaign", "expand", p, "--jobs-root", root) == 0
    p = _write(tmp_path, {"campaign": "grow", "base": BASE, "axes": {"params.U": [2e-5, 3e-5]}})
    capsys.readouterr()
    assert campaign_cli("campaign", "expand", p, "--jobs-root", root) == 0
    out = capsys.readouterr().out
    assert "2 new" in out and "1 job folder(s) from earlier expansions" in out
    assert len(json.loads((root / "grow" / "index.json").read_text())["jobs"]) == 2


def test_campaign_error_is_a_single_line():
    with pytest.raises(CampaignError) as ei:
        load_campaign({"campaign": "x", "base": "not\na mapping"})
    assert "\n" not in str(ei.value)


def test_shipped_campaign_files_parse():
    for f in sorted((Path(__file__).resolve().parents[1] / "campaigns").glob("*.yaml")):
        c = load_campaign(f)
        assert c.size() >= 1, f
        assert c.name == f.stem, f
