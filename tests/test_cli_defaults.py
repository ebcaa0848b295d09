"""The command line's defaults are the library's: each option either takes its default from the function or config
dataclass that uses it, or is listed here as one that only the command line has. A default written into
``amrls/cli.py`` by hand that disagrees with the library fails the first test; a new option with a default of its own
fails it until it is listed below."""

import inspect
import re
import subprocess
import sys
from pathlib import Path

import click

from amrls import bench, curves, training
from amrls.cli import cli
from amrls.evolution import hybrid as hgatdrl_module, saving
from amrls.evolution.garl import GARLConfig, garl
from amrls.experiments import hybrid as hybrid_section, plotting, reproduce


def parameter(function, name):
    return inspect.signature(function).parameters[name].default


GARL = GARLConfig()
# (command, option's parameter name) → the library's default, read here from its source (not through amrls.cli).
LIBRARY = {
    ("reproduce", "seed"): parameter(reproduce, "seed"),
    ("reproduce", "out"): parameter(reproduce, "out"),
    ("reproduce", "figure_format"): plotting.DEFAULT_FORMAT,
    ("reproduce", "dpi"): plotting.DEFAULT_DPI,
    ("sweep", "out"): parameter(reproduce, "out"),
    ("train", "max_steps"): parameter(training.train, "max_steps"),
    ("train", "seed"): parameter(training.train, "seed"),
    ("evaluate", "episodes"): parameter(saving.evaluate_policy, "episodes"),
    ("evaluate", "max_steps"): parameter(training.evaluate, "max_steps"),
    ("evaluate", "seed"): parameter(training.evaluate, "seed"),
    ("evolve", "generations"): GARL.generations,
    ("evolve", "population"): GARL.population,
    ("evolve", "children"): GARL.children,
    ("evolve", "exemplars"): GARL.n_exemplars,
    ("evolve", "starts"): GARL.n_starts,
    ("evolve", "max_steps"): GARL.max_steps,
    ("evolve", "mutation_rate"): GARL.mutation_base,
    ("evolve", "mutation_size"): GARL.mutation_size,
    ("evolve", "seed"): parameter(garl, "seed"),
    ("hybrid", "generations"): hybrid_section.GENERATIONS,
    ("hybrid", "population"): hybrid_section.POPULATION,
    ("hybrid", "exemplars"): hybrid_section.N_EXEMPLARS,
    ("hybrid", "starts"): hybrid_section.GARL_STARTS,
    ("hybrid", "garl_steps"): hybrid_section.GARL_STEPS,
    ("hybrid", "episodes"): hybrid_section.EPISODES,
    ("hybrid", "clone_into"): parameter(hgatdrl_module.hgatdrl, "clone_into"),
    ("hybrid", "max_records"): parameter(hgatdrl_module.hgatdrl, "max_records"),
    ("hybrid", "seed"): parameter(hgatdrl_module.hgatdrl, "seed"),
    ("bench", "runs"): parameter(bench.main, "runs"),
    ("plot", "column"): parameter(curves.plot_curves, "y"),
    ("plot", "window"): parameter(curves.plot_curves, "window"),
}
# Defaults no library function has (a function's required argument, or a choice only the command line makes).
CLI_ONLY = {
    ("reproduce", "backend"), ("sweep", "backend"),
    ("train", "env_id"), ("train", "episodes"),
    ("evolve", "env_id"), ("evolve", "policy"),
    ("hybrid", "env_id"), ("hybrid", "max_steps"), ("hybrid", "runs"),
    ("results-pages", "docs"),
}


def options_with_defaults():
    """``(command, option) → value`` of every option that has a value when it is not given (flags aside)."""
    for name, command in cli.commands.items():
        values = command.make_context(name, [], resilient_parsing=True).params  # as a run without options sees them
        for option in command.params:
            if isinstance(option, click.Option) and not option.is_flag and values[option.name] not in (None, ()):
                yield (name, option.name), values[option.name]


def test_every_default_is_the_library_s_or_the_command_line_s_own():
    seen = dict(options_with_defaults())
    unlisted = set(seen) - set(LIBRARY) - CLI_ONLY
    assert not unlisted, f"options with a default of their own, neither the library's nor in CLI_ONLY: {unlisted}"
    assert {key: seen.get(key) for key in LIBRARY} == {key: (Path(v) if isinstance(v, str) and key[1] == "out" else v)
                                                       for key, v in LIBRARY.items()}
    assert CLI_ONLY <= set(seen)  # a stale entry here fails too


def test_the_help_shows_the_library_s_defaults():
    for name, command in cli.commands.items():
        text = command.get_help(click.Context(command, info_name=name))
        assert "(dynamic)" not in text
    evolve = cli.commands["evolve"]
    text = " ".join(evolve.get_help(click.Context(evolve, info_name="evolve")).split())
    assert f"N_c, even. [default: {GARL.population}]" in text
    assert f"Children per family. [default: {GARL.children}]" in text


def test_the_command_line_imports_no_experiment_module_until_a_command_needs_one():
    # The experiments' defaults are read when a command needs them (amrls.cli.LibraryDefault): the sections import
    # matplotlib and every study, a second of start-up for `amrls --help` and `amrls train`.
    code = "import sys, amrls.cli; print(sorted(m for m in sys.modules if m.startswith('amrls.experiments')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_the_module_docstring_names_every_command():
    import amrls.cli

    first = amrls.cli.__doc__.split("\n\n", 1)[0]
    named = set(re.split(r"[\s,:;.()`]+", first))
    assert [name for name in cli.commands if name not in named] == []
