"""The `iwp` command line: exit codes and messages for bad configs and unstable gains."""
from codegen import cli


def test_stability_command_prints_the_table(repo, capsys):
    assert cli.main(["stability", "--config", str(repo / "configs/paper.toml")]) == 0
    assert "| (46) |" in capsys.readouterr().out


def test_generate_refuses_spong_2001(repo, tmp_path, capsys):
    code = cli.main(["generate", "--config", str(repo / "configs/spong-2001.toml"), "--out", str(tmp_path)])
    assert code == cli.EXIT_UNSTABLE
    err = capsys.readouterr().err
    assert "refused" in err and "(50)/(66)" in err and "1.34348" in err
    assert not any(tmp_path.iterdir()), "a refused generation must write nothing"


def test_generate_with_override_writes_output(repo, tmp_path):
    code = cli.main(["generate", "--config", str(repo / "configs/spong-2001.toml"), "--out", str(tmp_path),
                     "--allow-unstable"])
    assert code == 0
    assert "**NO**" in (tmp_path / "stability.md").read_text()


def test_bad_config_exits_with_a_message_naming_the_key(tmp_path, repo, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text((repo / "configs/paper.toml").read_text().replace("period = 0.001", "period = -0.001"))
    assert cli.main(["stability", "--config", str(bad)]) == cli.EXIT_BAD_CONFIG
    err = capsys.readouterr().err
    assert "timing.period" in err and "bad.toml" in err


def test_missing_config_file_is_a_clear_error(tmp_path, capsys):
    assert cli.main(["generate", "--config", str(tmp_path / "nope.toml"), "--out", str(tmp_path)]) == cli.EXIT_BAD_CONFIG
    assert "nope.toml" in capsys.readouterr().err
