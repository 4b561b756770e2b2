"""The CLI's error contract: a user's mistake gives one line naming the input, exit 2."""

from wheatnav.cli.main import main


def test_missing_scenario_file_names_the_file(tmp_path, capsys):
    missing = tmp_path / "nope.toml"
    rc = main(["simulate", "--scenario", str(missing), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert err == [f"wheatnav simulate: error: {missing}: No such file or directory"]


def test_bad_scenario_value_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[vehicle]\nslip = 0.5\n')
    rc = main(["simulate", "--scenario", str(bad), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1
    assert err[0].startswith("wheatnav simulate: error:") and "slip" in err[0] and "0.5" in err[0]
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_report_folder_that_is_a_file_fails_before_simulating(tmp_path, capsys, monkeypatch):
    from pathlib import Path

    import wheatnav
    import wheatnav.cli.simulate as sim

    def no_sim(*a, **k):  # the check must come before the (minutes-long) simulation
        raise AssertionError("simulated before checking --out")

    monkeypatch.setattr(sim, "run_one", no_sim)
    taken = tmp_path / "report.html"
    taken.write_text("x")
    for cmd in (["demo", "--out", str(taken)],
                ["simulate", "--scenario", str(Path(wheatnav.__file__).parent / "data" / "scenario_default.toml"),
                 "--out", str(taken)]):
        rc = main(cmd)
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and err == [f"wheatnav {cmd[0]}: error: --out {taken}: exists and is not a folder"]
    assert taken.read_text() == "x"


def test_simulate_warns_when_the_cut_edge_runs_left_of_the_camera(tmp_path, capsys, monkeypatch):
    from pathlib import Path

    import wheatnav
    import wheatnav.cli.simulate as sim

    class Stop(Exception):
        pass

    def no_sim(*a, **k):
        raise Stop

    monkeypatch.setattr(sim, "run_one", no_sim)
    scn = str(Path(wheatnav.__file__).parent / "data" / "scenario_default.toml")
    for sets, warned in ((["vehicle.cutter_width_m=1.5"], True), (["vehicle.cutter_width_m=1.5", "camera.left_m=0.15"],
                                                                  False), ([], False)):
        args = ["simulate", "--scenario", scn, "--out", str(tmp_path / "o")]
        for s in sets:
            args += ["--set", s]
        try:
            main(args)
        except Stop:
            pass
        err = capsys.readouterr().err
        assert ("wheatnav simulate: warning: the cut edge" in err) == warned, (sets, err)
        assert "0.15 m left of the camera's foot line" in err or not warned
