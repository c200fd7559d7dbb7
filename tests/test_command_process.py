"""The ``handbench`` command's process (handbench.__main__): the collector kept out of start-up
and exit, and nothing else changed — the same answers and exit codes as handbench.cli.main."""

import json
import subprocess
import sys

from conftest import BROAD_FILES

from handbench.cli import main


def test_the_collector_is_on_while_the_command_runs_and_its_code_is_the_exit_code():
    code = ("import gc, sys, handbench.cli\n"
            "seen = {}\n"
            "def fake(argv):\n"
            "    seen.update(enabled=gc.isenabled(), frozen=gc.get_freeze_count(), argv=argv)\n"
            "    return 3\n"
            "handbench.cli.main = fake\n"
            "from handbench.__main__ import run\n"
            "try:\n"
            "    run(['broad'])\n"
            "except SystemExit as e:\n"
            "    print(e.code, seen['enabled'], seen['frozen'] > 1000, seen['argv'], gc.isenabled())\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    # exit code 3 passed through; collector on during the command, the start-up's objects frozen
    assert p.stdout.split() == ["3", "True", "True", "['broad']", "True"], p.stdout + p.stderr


def test_python_m_handbench_gives_main_s_answer(capsys):
    f = str(BROAD_FILES[0])
    p = subprocess.run([sys.executable, "-m", "handbench", "broad", f, "--filter", "gncf", "--json"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert main(["broad", f, "--filter", "gncf", "--json"]) == 0
    assert json.loads(p.stdout) == json.loads(capsys.readouterr().out)
    bad = subprocess.run([sys.executable, "-m", "handbench", "broad", f, "--filter", "gncf", "--set", "alpha=abc"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "expected a number" in bad.stderr and "Traceback" not in bad.stderr
