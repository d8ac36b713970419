"""``lmstar accuracy`` is a registered command: help, and one-line errors for bad arguments."""

from __future__ import annotations


def test_accuracy_is_listed_and_has_help(lmstar_cli):
    top = lmstar_cli("--help")
    assert top.code == 0 and "accuracy" in top.out
    run = lmstar_cli("accuracy", "--help")
    assert run.code == 0
    for option in ("DATA_DIR", "--model", "--json", "--max-samples", "--seed", "--split"):
        assert option in run.out, option


def test_accuracy_bad_arguments_exit_2(lmstar_cli, tmp_path):
    lmstar_cli("accuracy").assert_bad_input("DATA_DIR")
    lmstar_cli("accuracy", tmp_path / "missing", "--json").assert_bad_input("missing")
    lmstar_cli("accuracy", tmp_path, "--seed", "x").assert_bad_input("--seed")
