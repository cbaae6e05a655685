"""benchmarks/sweep_summary.py: the per-seed table and the binned training curves of a results folder."""

import json
from pathlib import Path

import pytest
from benchmark_scripts import load_benchmark


@pytest.fixture(scope="module")
def sweep_summary():
    return load_benchmark("sweep_summary")


def _run(method: str, seed: int, mean_return: float, steps: list[int], returns: list[float]) -> dict:
    return {
        "run_id": f"reach-v3__{method}__seed{seed}",
        "status": "ok",
        "task": "Meta-World/reach-v3-Shift-v0",
        "task_name": "reach-v3",
        "method": method,
        "seed": seed,
        "mean_return": mean_return,
        "success_rate": 1.0,
        "env_steps": {"gate": 10, "total": 100},
        "curve": {"timesteps": steps, "mean_return": returns, "success_rate": [1.0] * len(steps)},
    }


def test_curves_average_the_episodes_of_each_bin(sweep_summary):
    runs = [
        _run("core", 1, 0.0, [100, 900, 1000, 1500], [1.0, 3.0, 5.0, 7.0]),
        _run("block", 0, 0.0, [2500], [9.0]),
    ]
    table = sweep_summary.curves(runs, every=1000)
    # columns sorted by (method, seed); bins (0, 1000], (1000, 2000], (2000, 3000]; 1000 falls in the first
    assert table.splitlines() == [
        "| reach-v3, env steps | block s0 | core s1 |",
        "|---|---|---|",
        "| 1000 | - | 3 |",
        "| 2000 | - | 7 |",
        "| 3000 | 9 | - |",
    ]
    with pytest.raises(SystemExit, match="--curves must be >= 1"):
        sweep_summary.curves(runs, every=0)


def test_summary_gives_the_worst_seed_and_cvar_and_renames_a_folders_method(sweep_summary, tmp_path):
    (tmp_path / "runs").mkdir()
    for seed, value in enumerate([10.0, 20.0, 30.0, 40.0, 50.0]):
        record = _run("core", seed, value, [1], [1.0])
        (tmp_path / "runs" / f"reach-v3__core__seed{seed}.json").write_text(json.dumps(record))
    runs = sweep_summary.load_runs(f"{tmp_path}:core=block")
    assert {r["method"] for r in runs} == {"block"}
    (row,) = sweep_summary.summary(runs).splitlines()[2:]
    # CVaR_40 of five seeds: the mean of the lowest two, (10 + 20) / 2; the gate's share 10 / 100
    assert row == (
        "| reach-v3 | block | 0, 1, 2, 3, 4 | 10, 20, 30, 40, 50 | 1.0, 1.0, 1.0, 1.0, 1.0 | 30 | 10 | 15 | 10% |"
    )


def test_rescored_scores_a_run_on_its_first_held_out_seeds_or_another_preset(sweep_summary):
    run = _run("core", 0, 2000.0, [1], [1.0])
    run["run_id"] = "reach-v3__core__seed0"
    run["eval"] = {
        "primary_preset": "moderate",
        "presets": {
            "nominal": {"returns": [0.0, 0.0, 0.0], "successes": [False] * 3},
            "moderate": {"returns": [4700.0, 1500.0, 4600.0], "successes": [True, False, True]},
        },
    }
    scored = sweep_summary.rescored(run, 2)
    # the first two moderate seeds: (4700 + 1500) / 2 and 1 success of 2; the run itself is unchanged
    assert (scored["mean_return"], scored["success_rate"]) == (3100.0, 0.5)
    assert run["mean_return"] == 2000.0
    # all three moderate seeds: 10800 / 3, 2 of 3; nominal's: 0 and none
    assert sweep_summary.rescored(run)["mean_return"] == pytest.approx(3600.0)
    assert sweep_summary.rescored(run, preset="nominal")["success_rate"] == 0.0
    with pytest.raises(SystemExit, match="evaluated on 3 held-out seeds"):
        sweep_summary.rescored(run, 4)
    with pytest.raises(SystemExit, match="--held-out must be >= 1"):
        sweep_summary.rescored(run, 0)
    with pytest.raises(SystemExit, match=r"evaluated on \['moderate', 'nominal'\]"):
        sweep_summary.rescored(run, preset="severe")


def test_selected_filters_by_task_seed_and_method(sweep_summary):
    run = {"task_name": "reach-v3", "seed": 2, "method": "core"}
    assert sweep_summary.selected(run, None, None, None)
    assert sweep_summary.selected(run, ["reach-v3"], [0, 1, 2], ["core", "core_no_gate"])
    assert not sweep_summary.selected(run, ["faucet-open-v3"], None, None)
    assert not sweep_summary.selected(run, None, [0, 1], None)
    assert not sweep_summary.selected(run, None, None, ["ppo"])


def test_against_gives_paired_differences_and_their_interval(sweep_summary):
    runs = [_run("core", s, 100.0 + 10.0 * s, [1], [1.0]) for s in range(3)]
    runs += [_run("base", s, 90.0 + 10.0 * s, [1], [1.0]) for s in range(4)]  # seed 3 has no core partner
    runs += [_run("other", s, 0.0, [1], [1.0]) for s in (0, 1)]
    (core_row, other_row) = sweep_summary.against(runs, "base").splitlines()[2:]
    # core is base + 10 on each shared seed 0-2, so every resample's CVaR_40 difference is +10 too
    assert core_row == "| reach-v3 | core | 0, 1, 2 | +10 | +10 | [+10, +10] |"
    # other against base on seeds 0, 1: means 0 vs 95; CVaR_40 of two seeds is the lower one, 0 vs 90
    assert other_row.startswith("| reach-v3 | other | 0, 1 | -95 | -90 |")
    # complete: only the seeds every method has (0, 1)
    (core_row, _) = sweep_summary.against(runs, "base", complete=True).splitlines()[2:]
    assert core_row == "| reach-v3 | core | 0, 1 | +10 | +10 | [+10, +10] |"
    with pytest.raises(SystemExit, match="--against 'ppo'"):
        sweep_summary.against(runs, "ppo")


def test_against_with_curves_is_refused_with_a_clear_error(sweep_summary, tmp_path, monkeypatch, capsys):
    argv = ["sweep_summary.py", str(tmp_path), "--curves", "1000", "--against", "core", "--out", "x.md"]
    monkeypatch.setattr("sys.argv", argv)
    with pytest.raises(SystemExit):
        sweep_summary.main()
    assert "--against compares final scores" in capsys.readouterr().err


def test_rises_give_each_methods_late_rise_and_level_over_seeds(sweep_summary):
    # window t > 2 of 4: seed 0 (3, 2), (4, 4) and seed 1 (3, 6), (4, 8): both slope 2 over a span of 2
    runs = [_run("core", 0, 0.0, [1, 2, 3, 4], [0.0, 0.0, 2.0, 4.0]), _run("core", 1, 0.0, [1, 2, 3, 4], [0, 0, 6, 8])]
    runs.append(_run("ppo", 0, 0.0, [1, 2, 3, 4], [1.0, 1.0, 1.0, 1.0]))
    header, _, core_row, ppo_row = sweep_summary.rises(runs, 0.5).splitlines()
    assert header.startswith("| task | method | seeds | training return, last 50% | rise over the last 50% |")
    # levels (2 + 4) / 2 and (6 + 8) / 2, mean 5; both rises 4, so the interval has no width
    assert core_row == "| reach-v3 | core | 0, 1 | 5 | +4 | [+4, +4] |"
    assert ppo_row.endswith("| reach-v3 | ppo | 0 | 1 | -0 | - |")  # a flat curve; one seed, no interval
    # complete: only seed 0, which both methods have
    assert sweep_summary.rises(runs, 0.5, complete=True).splitlines()[2].startswith("| reach-v3 | core | 0 | 3 |")
    short = {**_run("core", 2, 0.0, [1, 2], [1.0, 2.0]), "run_id": "reach-v3__core__seed2"}
    with pytest.raises(SystemExit, match="reach-v3__core__seed2: the last 10% of the curve has fewer than two"):
        sweep_summary.rises([short], 0.1)


def test_late_rise_with_curves_or_against_is_refused(sweep_summary, tmp_path, monkeypatch, capsys):
    for extra, message in ((["--curves", "1000"], "give one"), (["--against", "core"], "--against compares")):
        argv = ["sweep_summary.py", str(tmp_path), "--late-rise", "0.25", *extra, "--out", "x.md"]
        monkeypatch.setattr("sys.argv", argv)
        with pytest.raises(SystemExit):
            sweep_summary.main()
        assert message in capsys.readouterr().err


def test_figures_draw_each_tasks_curves_and_the_lowest_seeds_gate_timeline(sweep_summary, tmp_path):
    (tmp_path / "runs").mkdir()
    for seed in (1, 0):
        record = {**_run("core", seed, 0.0, [100, 200, 300], [1.0, 2.0, 3.0]), "gate_log": f"runs/g{seed}.jsonl"}
        (tmp_path / "runs" / f"reach-v3__core__seed{seed}.json").write_text(json.dumps(record))
        decision = {"iteration": 3, "decision": "promote", "observed_score": 1.0, "tau_yellow": -1.0, "tau_green": 0.0}
        (tmp_path / "runs" / f"g{seed}.jsonl").write_text(json.dumps(decision) + "\n")
    (tmp_path / "runs" / "g1.jsonl").unlink()  # only the lowest seed's log is read
    runs = sweep_summary.load_runs(str(tmp_path))
    written = sweep_summary.draw_figures(runs, str(tmp_path / "figures"), "core")
    assert [p.rsplit("/", 1)[1] for p in written] == ["curves_reach-v3.png", "gate_timeline_reach-v3.png"]
    assert all(Path(p).stat().st_size > 0 for p in written)
    # No run of the timeline's method: the curves alone
    assert [p.rsplit("/", 1)[1] for p in sweep_summary.draw_figures(runs, str(tmp_path / "f2"), "block")] == [
        "curves_reach-v3.png"
    ]


def test_a_folder_renames_several_methods_and_refuses_a_bad_rename(sweep_summary, tmp_path):
    (tmp_path / "runs").mkdir()
    for method in ("core_no_gate", "ppo_cvar", "trpo_u"):
        record = _run(method, 0, 10.0, [1], [1.0])
        (tmp_path / "runs" / f"reach-v3__{method}__seed0.json").write_text(json.dumps(record))
    runs = sweep_summary.load_runs(f"{tmp_path}:core_no_gate=no_gate_lin,ppo_cvar=ppo_cvar_lin")
    assert sorted(r["method"] for r in runs) == ["no_gate_lin", "ppo_cvar_lin", "trpo_u"]
    with pytest.raises(SystemExit, match="renamed twice"):
        sweep_summary.load_runs(f"{tmp_path}:ppo_cvar=a,ppo_cvar=b")
    with pytest.raises(SystemExit, match="FOLDER:OLD=NEW"):
        sweep_summary.load_runs(f"{tmp_path}:ppo_cvar=a,")
