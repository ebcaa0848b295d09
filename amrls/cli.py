"""The ``amrls`` command line: list, reproduce, train, evaluate, evolve, sweep, hybrid, bench, plot, compile,
results-pages, clear-cache (``amrls --help``; each command's ``--help``).

Every bad input ends with one line ``amrls: error: …`` and exit status 2. An option's default is the library's
(:func:`default_of`, :class:`LibraryDefault`), never written here again: ``tests/test_cli_defaults.py`` checks
each against its source, and that every other default is one the command line alone has.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import json
import os
import stat
import sys
import time
import tomllib
import warnings
from pathlib import Path

import click

from amrls import bench as bench_module, curves as curves_module, training
from amrls.aggregation.registry import RULES
from amrls.ensemble import EnsembleSpec
from amrls.evolution import hybrid as hybrid_module, saving
from amrls.evolution.garl import GARLConfig, garl
from amrls.exploration.rules import EXPLORATION_RULES, SCHEDULES, ExplorationSpec
from amrls.features.maps import FEATURE_KINDS, VECTOR_PARAMS
from amrls.learners.spec import ALGORITHMS
from amrls.weights.online import WEIGHT_METHODS, WeightSpec

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as shells report a process ended by Ctrl-C
#: Documented upper bounds of the counting options: far above any real use, low enough that a typo
#: (``--runs 1000000000000``) is refused at once instead of running silently for years.
MAX_RUNS = 100_000
MAX_EPISODES = 100_000_000
MAX_EVALUATE_EPISODES = 1_000_000
#: The largest ``--config`` file read; an ensemble description is a few hundred bytes.
MAX_CONFIG_BYTES = 1 << 20


def default_of(owner, name: str):
    """The default of parameter ``name`` of ``owner`` (a function, or a field of a dataclass such as
    :class:`~amrls.evolution.garl.GARLConfig`): the one place it is written, which an option takes as its own."""
    if dataclasses.is_dataclass(owner):
        value = owner.__dataclass_fields__[name].default
    else:
        value = inspect.signature(owner).parameters[name].default
    if value is dataclasses.MISSING or value is inspect.Parameter.empty:
        raise TypeError(f"{owner.__qualname__} has no default for {name}")
    return value


class LibraryDefault:
    """An option's default read from ``module:name`` (a constant; with ``parameter``, the default of that
    function's parameter or dataclass's field: :func:`default_of`) when click first needs it: the help (``str``)
    or a command run without the option (a call).

    For defaults that live in :mod:`amrls.experiments`, whose sections import matplotlib and every study: the
    module is imported only by the commands that read it, so ``amrls --help`` and ``amrls train`` stay quick.
    """

    def __init__(self, source: str, parameter: str | None = None):
        self.source, self.parameter = source, parameter

    def __call__(self):
        module, _, name = self.source.partition(":")
        owner = getattr(importlib.import_module(module), name)
        return owner if self.parameter is None else default_of(owner, self.parameter)

    def __str__(self) -> str:  # what click's help shows (a callable that is not a function is shown as str)
        return str(self())

    def __repr__(self) -> str:
        return f"LibraryDefault({self.source!r}, {self.parameter!r})"


REPRODUCE = "amrls.experiments:reproduce"
HYBRID = "amrls.experiments.hybrid"
"""Where ``amrls hybrid`` takes its GARL and on-line defaults: §5.5.2's HGATDRL settings."""


class CliError(click.ClickException):
    exit_code = EXIT_USAGE


def _fail(message: str):
    raise CliError(message)


def _one_line(message) -> str:
    """The message on one line (error texts from libraries may span several)."""
    return " ".join(str(message).split())


def _parse_settings(text: str, what: str) -> tuple[str, dict]:
    """``name:key=value,key=value`` → ``(name, {key: value})``; values become numbers where they look like one."""
    name, _, rest = text.partition(":")
    settings = {}
    for item in filter(None, (part.strip() for part in rest.split(","))):
        key, eq, value = item.partition("=")
        if not eq or not key.strip():
            _fail(f"bad {what} setting {item!r} in {text!r}; expected key=value")
        settings[key.strip()] = _number(value.strip())
    return name.strip(), settings


def _number(value: str):
    """``value`` as an int or float where it reads as one, else the text.

    An integer beyond int64 becomes a float (possibly ``inf``), so that the
    specs' range checks refuse it with their own message; as a Python int it
    would overflow later, on the way to the compiled code.
    """
    try:
        number = int(value)
    except ValueError:
        try:
            return float(value)
        except ValueError:
            return value
    return number if abs(number) < 1 << 63 else float(value)


def _features_from_options(config_features, features, env):
    """A feature map from ``--features KIND[:k=v,...]`` (lists as ``low=-1.2/-0.07``) or the config's table.

    A kind whose box can come from the observation space (``FeatureKind.from_space``)
    takes it from there unless the box is given.
    """
    from amrls.features.maps import feature_map_for_space

    if features is not None:
        kind, settings = _parse_settings(features, "features")
        for key in VECTOR_PARAMS:
            if key in settings:
                try:
                    settings[key] = [float(v) for v in str(settings[key]).split("/")]
                except ValueError:
                    _fail(f"features {key} must be numbers separated by '/', got {settings[key]!r}")
    elif config_features is not None:
        if not isinstance(config_features, dict) or "kind" not in config_features:
            _fail(f"the config's [features] table needs a kind: one of {', '.join(FEATURE_KINDS)}")
        settings = dict(config_features)
        kind = settings.pop("kind")
    else:
        return None
    return feature_map_for_space(env.observation_space, kind, **settings)


def _file_stem(ctx, param, value: str | None) -> Path | None:
    """``--save PATH``: a file name to which ``.npz`` and ``.json`` are added, so not empty nor a folder."""
    if value is None:
        return None
    if not Path(value).name or value.endswith(("/", os.sep)) or Path(value).is_dir():
        raise click.BadParameter(f"{value!r} is not a file name (PATH becomes PATH.npz and PATH.json)")
    return Path(value)


def _writable_folder(out: Path) -> None:
    """Make ``out`` and check that a file can be written in it, before any computing."""
    out.mkdir(parents=True, exist_ok=True)
    if not os.access(out, os.W_OK | os.X_OK):
        raise OSError(13, "Permission denied (cannot write there)", str(out))


def _refuse_unread(what: str, name: str, given, reads) -> None:
    """One error line for settings that ``name`` (a learner algorithm or weight method) does not read.

    The specs ignore such settings; typed on the command line they are a mistake (``sarsa:beta=0.5``
    changes nothing), so the line names what ``name`` does read.
    """
    unread = [key for key in given if key not in reads]
    if unread:
        _fail(f"{what} {name} does not use {', '.join(unread)}; it takes {', '.join(reads) or 'no settings'}")


def _read_config(config) -> dict:
    """The TOML table of ``--config``: a regular file of at most :data:`MAX_CONFIG_BYTES`.

    Checked before reading: a FIFO would block forever and ``/dev/zero``
    never ends.
    """
    path = Path(config)
    try:
        info = path.stat()
    except FileNotFoundError:
        _fail(f"config file {config} not found")
    except OSError as exc:
        _fail(f"cannot read config file {config}: {exc.strerror or exc}")
    if not stat.S_ISREG(info.st_mode):
        _fail(f"config file {config} is not a regular file")
    if info.st_size > MAX_CONFIG_BYTES:
        _fail(f"config file {config} is {info.st_size:,} bytes; an ensemble description is at most "
              f"{MAX_CONFIG_BYTES:,}")
    try:
        return tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        _fail(f"config file {config} is not valid TOML: {exc}")
    except OSError as exc:
        _fail(f"cannot read config file {config}: {exc.strerror or exc}")


def _spec_from_options(config, learners, rule, weights, exploration):
    data: dict = _read_config(config) if config else {}
    if learners:
        data["learners"] = []
        for text in learners:
            name, settings = _parse_settings(text, "learner")
            data["learners"].append({"algorithm": name, **settings})
    # ``is not None``: an empty --rule '' is a mistake to refuse, not a request for the default.
    if rule is not None:
        data["rule"] = rule
    if weights is not None:
        name, settings = _parse_settings(weights, "weights")
        data["weights"] = {"method": name, **settings}
    if exploration is not None:
        name, settings = _parse_settings(exploration, "exploration")
        data["exploration"] = {"kind": name, **settings}
    config_features = data.pop("features", None)
    if "learners" not in data:
        _fail("describe the ensemble: give --learner (repeatable) or --config FILE.toml")
    return _spec_from_dict(data, f" in {config}" if config else ""), config_features


def _spec_from_dict(data: dict, where: str = "") -> EnsembleSpec:
    """An ensemble from its table (``--config``, a sweep's specs); settings no learner or weight method reads are
    refused (:func:`_refuse_unread`). ``where`` (`` in FILE``) goes into the error line."""
    try:
        spec = EnsembleSpec.from_dict(data)
    except (TypeError, AttributeError, KeyError) as exc:  # a value of a type no spec check foresaw
        _fail(f"invalid ensemble description{where}: {exc}")
    for learner, entry in zip(spec.learners, data["learners"]):
        _refuse_unread("learner", learner.algorithm, set(entry) - {"algorithm"}, ALGORITHMS[learner.algorithm].params)
    given_weights = dict(data.get("weights", {}))
    given_weights.pop("method", None)
    _refuse_unread("weight method", spec.weights.method, given_weights, WEIGHT_METHODS[spec.weights.method].params)
    return spec


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="amrls")
def cli():
    """AMRLS: several reinforcement-learning learners acting as one agent."""


@cli.command("list")
def list_experiments():
    """Every experiment id, one line each."""
    from amrls.experiments import EXPERIMENTS

    width = max(map(len, EXPERIMENTS))
    for exp in EXPERIMENTS.values():
        click.echo(f"{exp.id:<{width}}  {exp.title} ({exp.section})")


@cli.command()
@click.argument("ids", nargs=-1, required=True)
@click.option("--runs", type=click.IntRange(min=1, max=MAX_RUNS), default=None, help="Independent runs per condition (default: each study's, the dissertation's).")
@click.option("--seed", type=click.IntRange(min=0), default=LibraryDefault(REPRODUCE, "seed"), show_default=True, help="Experiment seed; run r of a condition uses child r of SeedSequence([seed, stream]), the stream a hash of the study and condition.")
@click.option("--jobs", type=click.IntRange(min=1), default=None, help="Threads (default: all cores). Results do not depend on it.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=LibraryDefault(REPRODUCE, "out"), show_default=True)
@click.option("--fresh", is_flag=True, help="Recompute every study, even one stored in OUT/studies/ by an earlier run with the same arguments.")
@click.option("--format", "figure_format", type=click.Choice(["png", "pdf", "svg"]), default=LibraryDefault("amrls.experiments.plotting:DEFAULT_FORMAT"), show_default=True, help="Figure file format.")
@click.option("--dpi", type=click.IntRange(min=10, max=2400), default=LibraryDefault("amrls.experiments.plotting:DEFAULT_DPI"), show_default=True, help="Figure resolution (png).")
@click.option("--quiet", "-q", is_flag=True, help="No progress and no per-number lines: one line per experiment.")
@click.option("--backend", type=click.Choice(["local", "ray"]), default="local", show_default=True, help="Where the runs are computed: this process, or Ray tasks (pip install 'amrls[ray]'; see docs/cluster.md). Results do not depend on it.")
@click.option("--address", default=None, help="With --backend ray: a cluster to join (auto, or HOST:PORT of its head); none starts a local Ray instance.")
@click.option("--chunk", type=click.IntRange(min=1, max=MAX_RUNS), default=None, help="Runs per chunk (default: amrls.experiments.chunks.RUN_CHUNK, or the threads if more): the unit computed, stored in OUT/studies/KEY/chunks/ as it completes, and resumed after an interruption.")
def reproduce(ids, runs, seed, jobs, out, fresh, figure_format, dpi, quiet, backend, address, chunk):
    """Reproduce tables and figures, for example table-5.1 figure-5.2 (`all`: every one).

    Each study is stored in OUT/studies/ as soon as it finishes and each experiment in OUT/ID/ as soon as its
    studies are; an interrupted run keeps them, and the same command again reuses them (see docs/outputs.md).
    """
    from amrls.experiments import (EXPERIMENTS, STUDIES, STUDY_SIZES, check_requirements, reproduce as run, resolve_ids,
                                   studies_for)
    from amrls.experiments.base import format_number
    from amrls.progress import ReproduceProgress
    from amrls.utils.jit import compile_notice

    try:
        ids = resolve_ids(list(ids))
        check_requirements(ids, backend)  # a missing optional package is said before any run, not after
    except ValueError as exc:
        _fail(str(exc))
    from amrls.utils.lock import exclusive_folder

    _writable_folder(out)  # fail on an unusable --out before hours of runs, not after
    compile_notice.enabled = compile_notice.enabled and not quiet
    totals = {k: STUDY_SIZES[k] * (runs or STUDIES[k].default_runs) for k in studies_for(ids)}
    try:
        with exclusive_folder(out), ReproduceProgress({i: EXPERIMENTS[i].studies for i in ids}, totals,
                                                      quiet=quiet) as shown:
            written = run(ids, runs=runs, seed=seed, jobs=jobs, out=out, fresh=fresh, figure_format=figure_format,
                          dpi=dpi, progress=shown.advance, on_study=shown.study_done,
                          on_experiment=shown.experiment_done, backend=backend, address=address, chunk=chunk)
    except KeyboardInterrupt:
        click.echo(f"amrls: finished studies and chunks are kept in {out / 'studies'}; the same command reuses them",
                   err=True)
        raise
    for exp_id, (records, figures) in written.items():
        click.echo(f"{exp_id}: {out / exp_id / 'report.md'} ({len(records)} numbers, {len(figures)} figures)")
        if quiet:
            continue
        for rec in records:
            paper = "" if rec.paper is None else f"   paper {format_number(rec.paper)}"
            click.echo(f"  {rec.row:>22} | {rec.column:<12} {format_number(rec.mean):>9} ± "
                       f"{format_number(rec.std):<9}{paper}")


def _table(title: str, rows) -> str:
    """A help section that click prints as it is (``\\b``): a title, then ``name  text`` rows aligned.

    A row's text may hold several lines; the later ones are indented under the first.
    """
    rows = list(rows)
    width = max(len(name) for name, _ in rows)
    lines = [title]
    for name, text in rows:
        first, *rest = text.split("\n")
        lines.append(f"  {name:<{width}}  {first}")
        lines.extend(f"  {'':<{width}}  {line}" for line in rest)
    return "\b\n" + "\n".join(lines)


def _settings(params, note: str = "", aliases=()) -> str:
    """The continuation line of a row: the settings an entry takes, how they default, its other names."""
    text = f"settings: {', '.join(params)}" if params else "no settings"
    if note:
        text += f" ({note})"
    if aliases:
        text += f"; also {', '.join(aliases)}"
    return text


DEFAULT_RULE = default_of(EnsembleSpec, "rule")
DEFAULT_WEIGHTS = default_of(WeightSpec, "method")
DEFAULT_EXPLORATION = default_of(ExplorationSpec, "kind")

RULE_HELP = f"Aggregation rule: {', '.join(RULES)} (default {DEFAULT_RULE}; see the list below)."
LEARNER_HELP = ("A learner as ALGORITHM[:key=value,...], repeatable; e.g. sarsa_lambda:lam=0.5,alpha=0.1. "
                f"ALGORITHM: {', '.join(ALGORITHMS)} (see the list below).")
WEIGHTS_HELP = (f"Weight method[:key=value,...]: {', '.join(WEIGHT_METHODS)} (default {DEFAULT_WEIGHTS}; "
                "see the list below).")
EXPLORATION_SETTINGS = [name for name in ExplorationSpec.__dataclass_fields__ if name != "kind"]
EXPLORATION_HELP = (f"Exploration rule[:key=value,...]: {', '.join(EXPLORATION_RULES)} (default "
                    f"{DEFAULT_EXPLORATION}); settings {', '.join(EXPLORATION_SETTINGS)} "
                    f"(schedule: {', '.join(SCHEDULES)}).")
FEATURES_HELP = (f"Feature map for Box observations, KIND[:key=value,...]: {', '.join(FEATURE_KINDS)} "
                 "(see the list below); lists as low=-1.2/-0.07.")

TRAIN_EPILOG = "\n\n".join([
    _table(f"Aggregation rules (--rule, default {DEFAULT_RULE}):",
           ((name, info.description) for name, info in RULES.items())),
    _table("Learners (--learner ALGORITHM[:key=value,...]):",
           ((name, info.description + (f"; {info.n_actions} actions only" if info.n_actions else "") + "\n"
             + _settings(info.params, aliases=info.aliases)) for name, info in ALGORITHMS.items())),
    _table(f"Weight methods (--weights METHOD[:key=value,...], default {DEFAULT_WEIGHTS}):",
           ((name, f"{info.description}; {_settings(info.params)}") for name, info in WEIGHT_METHODS.items())),
    _table(f"Exploration (--exploration RULE[:{','.join(f'{name}=...' for name in EXPLORATION_SETTINGS)}], "
           f"default {DEFAULT_EXPLORATION}):",
           [*((name, info.description + (f"; start, end: {info.parameter}" if info.parameter else ""))
              for name, info in EXPLORATION_RULES.items()),
            *((f"schedule={name}", info.formula) for name, info in SCHEDULES.items())]),
    _table("Feature maps (--features KIND[:key=value,...]):",
           ((name, f"{info.description}\n{_settings(info.params, info.space_note, info.aliases)}")
            for name, info in FEATURE_KINDS.items())),
])


@cli.command(epilog=TRAIN_EPILOG)
@click.option("--env", "env_id", default="amrls/Maze-v0", show_default=True, help="A Gymnasium id with Discrete actions; observations Discrete, a Tuple/Dict of Discrete parts (numbered as one state), or a Box with --features.")
@click.option("--config", type=click.Path(dir_okay=False), help="TOML file describing the ensemble (flags override it).")
@click.option("--learner", "learners", multiple=True, help=LEARNER_HELP)
@click.option("--rule", help=RULE_HELP)
@click.option("--weights", help=WEIGHTS_HELP)
@click.option("--exploration", help=EXPLORATION_HELP)
@click.option("--features", help=FEATURES_HELP)
@click.option("--episodes", type=click.IntRange(min=1, max=MAX_EPISODES), default=200, show_default=True)
@click.option("--max-steps", type=click.IntRange(min=1, max=MAX_EPISODES), default=default_of(training.train, "max_steps"), show_default=True, help="Step cap per episode.")
@click.option("--seed", type=int, default=default_of(training.train, "seed"), show_default=True)
@click.option("--save", "save_path", type=click.Path(dir_okay=False), callback=_file_stem, help="Write the trained agent to PATH.npz + PATH.json.")
@click.option("--curve", type=click.Path(dir_okay=False, path_type=Path), help="Write the per-episode learning curve to this CSV.")
@click.option("--checkpoint-every", type=click.IntRange(min=1), default=None,
              help="Also save the agent to --save PATH every N episodes (atomically: a crash keeps the last one).")
@click.option("--tensorboard", "tensorboard", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Write TensorBoard scalars to DIR/AMRLS_N, N the next run number (pip install "
                   "'amrls[tensorboard]'; docs/sb3.md).")
def train(env_id, config, learners, rule, weights, exploration, features, episodes, max_steps, seed, save_path,
          curve, checkpoint_every, tensorboard):
    """Train an ensemble on a Gymnasium environment; print a JSON summary."""
    from rich.progress import Progress

    from amrls.training import check_actions, make_agent, make_env, train as run_training

    if save_path:
        _writable_folder(save_path.parent)  # refused now, not after the training
    if checkpoint_every and not save_path:
        _fail("--checkpoint-every needs --save PATH (where the checkpoints go)")
    spec, config_features = _spec_from_options(config, learners, rule, weights, exploration)
    env = make_env(env_id)
    check_actions(env, env_id)  # continuous actions are the first thing to say, before any feature-map setting
    feature_map = _features_from_options(config_features, features, env)
    agent = make_agent(spec, env, seed, feature_map, option="--features")
    meta = {"env": env_id}
    from amrls.curves import CSVLogger, TensorBoardLogger, next_run_dir

    # A row per episode as it ends: a crash keeps the curve so far.
    logs = [TensorBoardLogger(next_run_dir(tensorboard), agent)] if tensorboard else []
    if curve:
        logs.append(CSVLogger(curve))

    def on_episode(record):
        bar.advance(task)
        for log in logs:
            log(record)
        if checkpoint_every and record.episode % checkpoint_every == 0:
            agent.save(save_path, meta)

    try:
        with Progress(disable=not sys.stderr.isatty(), transient=True) as bar:
            task = bar.add_task("training", total=episodes)
            # On amrls's own tasks the compiled loop runs `chunk` episodes per call (then on_episode for each):
            # checkpoints fall on their episodes, and the bar moves.
            records = run_training(agent, env, episodes, seed=seed, max_steps=max_steps, on_episode=on_episode,
                                   chunk=checkpoint_every or max(1, episodes // 50), td_errors=bool(tensorboard))
    finally:
        for log in logs:
            log.close()
    last = records[-min(10, len(records)):]
    summary = {
        "env": env_id,
        "ensemble": spec.label,
        "episodes": episodes,
        "mean_steps_last_10": sum(r.steps for r in last) / len(last),
        "mean_return_last_10": sum(r.total_reward for r in last) / len(last),
        "weights": [round(w, 4) for w in agent.weights.tolist()],
    }
    if save_path:
        summary["saved"] = str(agent.save(save_path, meta))
    if tensorboard:
        summary["tensorboard"] = str(logs[0].log_dir)
    click.echo(json.dumps(summary, indent=2, ensure_ascii=False))


@cli.command()
@click.argument("path", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--env", "env_id", default=None, help="Environment id (default: the one the agent was trained on).")
@click.option("--episodes", type=click.IntRange(min=1, max=MAX_EVALUATE_EPISODES),
              default=default_of(saving.evaluate_policy, "episodes"), show_default=True,
              help=f"Greedy episodes (at most {MAX_EVALUATE_EPISODES:,}: each is stepped in Python).")
@click.option("--max-steps", type=click.IntRange(min=1, max=MAX_EPISODES), default=default_of(training.evaluate, "max_steps"),
              show_default=True)
@click.option("--seed", type=click.IntRange(min=0), default=default_of(training.evaluate, "seed"), show_default=True,
              help="Episode k resets the environment with seed+k; greedy ties draw from a stream of this seed.")
@click.option("--allow-import", is_flag=True,
              help="Let a recorded `module:Env` id import its module (off: ids from a file must be registered).")
def evaluate(path, env_id, episodes, max_steps, seed, allow_import):
    """Load a saved agent (or GARL policy) and evaluate its exploration-free policy; print a JSON summary."""
    from amrls.ensemble import SAVE_KIND, AMRLSAgent
    from amrls.evolution.saving import POLICY_FILE_KIND, evaluate_policy
    from amrls.saved import saved_kind
    from amrls.training import check_agent_fits, evaluate as run_eval, make_env, recorded_env_id

    kind = saved_kind(path)
    if kind == POLICY_FILE_KIND:  # a GARL policy (amrls evolve --save)
        summary = evaluate_policy(path, env=env_id, episodes=episodes, max_steps=max_steps, seed=seed,
                                  allow_import=allow_import)
        click.echo(json.dumps(summary, indent=2, ensure_ascii=False))
        return
    if kind != SAVE_KIND:
        _fail(f"{path} holds a saved {kind!r}; amrls evaluate reads {SAVE_KIND!r}")
    agent = AMRLSAgent.load(path)
    if env_id is None and "env" not in agent.metadata:
        _fail(f"{path}: no environment recorded; pass --env")
    env_id = env_id or recorded_env_id(agent.metadata["env"], path, allow_import)
    env = make_env(env_id)
    check_agent_fits(agent, env, env_id)
    summary = {"env": env_id, "agent": str(path), "ensemble": agent.spec.label,
               **run_eval(agent, env, episodes, seed=seed, max_steps=max_steps)}
    click.echo(json.dumps(summary, indent=2, ensure_ascii=False))


@cli.command()
@click.option("--env", "env_id", default="cartpole", show_default=True,
              help="A registered task (cartpole, mountain_car: compiled evaluation) or a Gymnasium id with a Box "
                   "observation and discrete actions (stepped in Python, much slower).")
@click.option("--policy", type=click.Choice(["ebp", "lcbp", "pcbp"]), default="lcbp", show_default=True,
              help="Exemplar-based, linear or polynomial coefficient-based policy (§4.1.2).")
@click.option("--generations", type=int, default=default_of(GARLConfig, "generations"), show_default=True)
@click.option("--population", type=int, default=default_of(GARLConfig, "population"), show_default=True, help="N_c, even.")
@click.option("--children", type=int, default=default_of(GARLConfig, "children"), show_default=True, help="Children per family.")
@click.option("--exemplars", type=int, default=default_of(GARLConfig, "n_exemplars"), show_default=True, help="N_g of an EBP.")
@click.option("--starts", type=int, default=default_of(GARLConfig, "n_starts"), show_default=True, help="Start states per evaluation.")
@click.option("--max-steps", type=int, default=default_of(GARLConfig, "max_steps"), show_default=True, help="Episode cap (Eq. 4.10's success).")
@click.option("--mutation-rate", type=float, default=default_of(GARLConfig, "mutation_base"), show_default=True,
              help="Eq. (4.7)'s largest mutation rate (1: every child but its family's best is mutated).")
@click.option("--mutation-size", type=float, default=default_of(GARLConfig, "mutation_size"), show_default=True,
              help="The CBP mutation k·(1 ± size); above 1 it can flip a coefficient's sign (docs/evolution.md).")
@click.option("--target", type=float, default=default_of(GARLConfig, "target_fitness"), help="Stop when the best fitness reaches this.")
@click.option("--seed", type=int, default=default_of(garl, "seed"), show_default=True)
@click.option("--jobs", type=click.IntRange(min=1), default=None, help="Threads (default: all cores). Results do not depend on it.")
@click.option("--save", "save_path", type=click.Path(dir_okay=False), callback=_file_stem, help="Write the best policy to PATH.npz + PATH.json.")
def evolve(env_id, policy, generations, population, children, exemplars, starts, max_steps, mutation_rate,
           mutation_size, target, seed, jobs, save_path):
    """Search a policy with GARL (§4.1): one progress line per generation; print a JSON summary.

    The defaults are GARLConfig's (§4.1.2's N_c = 50, N_g = 100, Eq. 4.7's rate 0.1, the ±5 % CBP mutation, Eq. 4.10's
    100,000-step success); at Table 4.1's budget, `--population 20 --children 1 --mutation-rate 1
    --mutation-size 2` lift LCBP from 30.6 to 56.9 test states (GARL tuned alone; docs/evolution.md)."""
    from rich.console import Console

    from amrls.evolution.saving import landscape_for, save_policy

    config = GARLConfig(population=population, children=children, generations=generations, n_exemplars=exemplars,
                        n_starts=starts, max_steps=max_steps, mutation_base=mutation_rate,
                        mutation_size=mutation_size, target_fitness=target)
    if save_path:
        _writable_folder(save_path.parent)  # refused now, not after the whole search
    landscape = landscape_for(env_id, jobs)
    console = Console(stderr=True)
    result = garl(landscape, policy, config, seed=seed, progress=lambda g, best, mean, evals: console.print(
        f"generation {g:4d}  best {best:12.4f}  mean {mean:12.4f}  episodes {evals}", highlight=False))
    summary = {"env": env_id, "policy": policy, "generations": result.generations, "stopped": result.stopped,
               "episodes": result.evaluations, "best_fitness": round(result.best_fitness, 4)}
    if save_path:
        summary["saved"] = str(save_policy(save_path, policy, result.best, env=env_id, obs_size=landscape.obs_size,
                                           n_actions=landscape.n_actions, scale=landscape.scale,
                                           metadata={"best_fitness": result.best_fitness, "seed": seed,
                                                     "config": {k: v for k, v in vars(config).items()}}))
    click.echo(json.dumps(summary, indent=2, ensure_ascii=False))


@cli.command()
@click.option("--config", required=True, type=click.Path(dir_okay=False), help="The sweep's TOML file (docs/cluster.md).")
@click.option("--runs", type=click.IntRange(min=1, max=MAX_RUNS), default=None, help="Runs per spec (default: the file's runs).")
@click.option("--jobs", type=click.IntRange(min=1), default=None, help="Threads (ray: CPUs per task). Results do not depend on it.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=LibraryDefault(REPRODUCE, "out"), show_default=True, help="As reproduce's.")
@click.option("--fresh", is_flag=True, help="Recompute, even a sweep stored in OUT/studies/ by an earlier run with the same arguments.")
@click.option("--backend", type=click.Choice(["local", "ray"]), default="local", show_default=True, help="This process, or Ray tasks (pip install 'amrls[ray]').")
@click.option("--address", default=None, help="With --backend ray: a cluster to join (auto or HOST:PORT); none starts a local instance.")
@click.option("--chunk", type=click.IntRange(min=1, max=MAX_RUNS), default=None, help="Runs per chunk (default: amrls.experiments.chunks.RUN_CHUNK, or the threads if more).")
def sweep(config, runs, jobs, out, fresh, backend, address, chunk):
    """Run a grid of ensemble specs on one task over R seeded runs; write OUT/sweep-NAME/sweep.csv (one row per
    spec and run), summary.json and summary.png. Stored and resumed as reproduce's studies are."""
    from amrls.experiments import run_study
    from amrls.experiments.chunks import make_backend
    from amrls.experiments.sweep import parse_sweep, sweep_study, write_sweep
    from amrls.utils.lock import exclusive_folder

    import dataclasses

    data = _read_config(config)
    parsed = parse_sweep(data, name=Path(config).stem, max_runs=MAX_RUNS)
    parsed = dataclasses.replace(parsed, runs=runs or parsed.runs)  # --runs overrides the file's
    study = sweep_study(parsed, lambda description: _spec_from_dict(description, f" in {config}"))
    _writable_folder(out)
    try:
        with exclusive_folder(out):
            results, status = run_study(study, runs=parsed.runs, seed=parsed.seed, jobs=jobs, out=out, fresh=fresh,
                                        backend=make_backend(backend, address, jobs), chunk=chunk)
            folder = out / parsed.study_key
            paths = write_sweep(folder, parsed, results)
    except KeyboardInterrupt:
        click.echo(f"amrls: finished chunks are kept in {out / 'studies'}; the same command resumes from them", err=True)
        raise
    click.echo(f"{parsed.study_key}: {len(parsed.specs)} specs x {parsed.runs} runs {status}; {paths['table']}")
    summary = json.loads(paths["summary"].read_text())
    for entry in summary["specs"]:
        click.echo(f"  {entry['spec']:<32} final steps {entry['final_steps_mean']:9.4g} ± "
                   f"{entry['final_steps_std']:<9.4g} success {100 * entry['success_share']:5.1f} %")


@cli.command()
@click.option("--env", "env_id", default="cartpole", show_default=True, help="A registered task (cartpole, pitch, altitude, …).")
@click.option("--learner", "learners", multiple=True, help=LEARNER_HELP)
@click.option("--rule", help=RULE_HELP)
@click.option("--exploration", help=EXPLORATION_HELP)
@click.option("--generations", type=click.IntRange(min=1), default=LibraryDefault(f"{HYBRID}:GENERATIONS"), show_default=True)
@click.option("--population", type=int, default=LibraryDefault(f"{HYBRID}:POPULATION"), show_default=True, help="N_c, even.")
@click.option("--exemplars", type=int, default=LibraryDefault(f"{HYBRID}:N_EXEMPLARS"), show_default=True, help="N_g of the EBP.")
@click.option("--starts", type=int, default=LibraryDefault(f"{HYBRID}:GARL_STARTS"), show_default=True, help="GARL start states per evaluation (the task's random start when it has one).")
@click.option("--garl-steps", type=int, default=LibraryDefault(f"{HYBRID}:GARL_STEPS"), show_default=True, help="GARL episode cap; the cloned rollouts last as long.")
@click.option("--error", default=None, metavar="INDEX:LIMIT", help="Fitness Eq. 4.1, Σ (1 − |obs[INDEX]/LIMIT|) (default: the task's Eq. 4.10 or return).")
@click.option("--episodes", type=click.IntRange(min=1, max=MAX_EPISODES), default=LibraryDefault(f"{HYBRID}:EPISODES"), show_default=True, help="On-line TD episodes.")
@click.option("--max-steps", type=click.IntRange(min=1, max=MAX_EPISODES), default=5000, show_default=True, help="On-line episode cap.")
@click.option("--clone-into", type=click.Choice(hybrid_module.CLONE_TARGETS), default=default_of(hybrid_module.hgatdrl, "clone_into"), show_default=True,
              help="The cloned table's states: the task's feature map's cells (altitude: Table 5.16's sections), or "
                   "prototype cells, the exemplars' and recorded states themselves (nearest prototype).")
@click.option("--max-records", type=click.IntRange(min=0), default=default_of(hybrid_module.hgatdrl, "max_records"), show_default=True,
              help="--clone-into prototypes: recorded states spread along the rollouts (then those the condensing adds).")
@click.option("--runs", type=click.IntRange(min=1, max=MAX_RUNS), default=1, show_default=True)
@click.option("--seed", type=int, default=default_of(hybrid_module.hgatdrl, "seed"), show_default=True)
@click.option("--jobs", type=click.IntRange(min=1), default=None, help="Threads (default: all cores).")
def hybrid(env_id, learners, rule, exploration, generations, population, exemplars, starts, garl_steps, error, episodes,
           max_steps, clone_into, max_records, runs, seed, jobs):
    """HGATDRL (§4.4): GARL (EBP) → experience cloning (§4.3) into the task's feature map or into prototype
    cells → on-line TD; print a JSON summary. GARL's settings and the episodes default to §5.5.2's (the
    altitude study's, amrls.experiments.hybrid), its two children a family too."""
    import numpy as np

    from amrls.envs import get_task
    from amrls.evolution.evaluate import error_reward, return_fitness
    from amrls.evolution.garl import TaskLandscape
    from amrls.experiments import hybrid as section

    spec, _ = _spec_from_options(None, learners or ("sarsa_lambda",), rule, None, exploration)
    info = get_task(env_id)
    task = info.make()
    search_task = info.random_start_task(task) if info.random_start is not None else task
    options = {}
    if error is not None:
        index, _, limit = error.partition(":")
        try:
            options = dict(fitness=return_fitness, step_value=error_reward,
                           fit_params=np.array([1.0, float(limit), float(int(index))]))
        except ValueError:
            _fail(f"--error must be INDEX:LIMIT (an observation index and its limit), got {error!r}")
        if not 0 <= int(index) < info.obs_size or not 0 < float(limit) < float("inf"):  # inf: a constant fitness
            _fail(f"--error: index must lie in 0..{info.obs_size - 1} and the limit be finite and > 0, got {error!r}")
    config = GARLConfig(population=population, children=section.CHILDREN, generations=generations,
                        n_exemplars=exemplars, n_starts=starts, max_steps=garl_steps)
    features = info.default_features() if clone_into == "features" else None
    rec = hybrid_module.hgatdrl(spec, TaskLandscape(search_task, jobs=jobs, **options), features, garl_config=config,
                                runs=runs, max_episodes=episodes, episode_cap=max_steps, task=task, seed=seed,
                                jobs=jobs, clone_into=clone_into, max_records=max_records)
    last = rec.steps[:, -min(10, episodes):]
    click.echo(json.dumps({"env": env_id, "ensemble": spec.label, "runs": runs, "clone_into": clone_into,
                           "garl_fitness": [round(float(f), 4) for f in rec.garl_fitness],
                           "cloned_cells": rec.cloned_cells.tolist(), "cloned_pairs": rec.cloned_pairs.tolist(),
                           "first_episode_steps": rec.steps[:, 0].tolist(),
                           "mean_steps_last_10": [round(float(v), 1) for v in last.mean(axis=1)]},
                          indent=2, ensure_ascii=False))


@cli.command()
@click.option("--runs", type=click.IntRange(min=1, max=MAX_RUNS), default=default_of(bench_module.main, "runs"), show_default=True, help="Runs for the all-cores lines.")
@click.option("--quick", is_flag=True, help="Fewer episodes (a smoke run).")
@click.option("--all", "everything", is_flag=True,
              help="Every line (control, aircraft, pursuit, the agent's step, GARL): minutes, said first.")
def bench(runs, quick, everything):
    """Print env-steps per second of the compiled loops beside a plain-NumPy reference (a short set; --all)."""
    bench_module.main(runs=runs, quick=quick, everything=everything)


@cli.command()
@click.argument("curves", nargs=-1, required=True, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Figure file (default: the first CSV's name with .png; .pdf and .svg work too).")
@click.option("--y", "column", type=click.Choice(["return", "steps"]), default=default_of(curves_module.plot_curves, "y"), show_default=True)
@click.option("--window", type=click.IntRange(min=1), default=default_of(curves_module.plot_curves, "window"), show_default=True, help="Moving-average window (episodes).")
def plot(curves, out, column, window):
    """Plot training curves written by `amrls train --curve` (or the CSV logger), a line per CSV."""
    out = out or curves[0].with_suffix(".png")
    click.echo(str(curves_module.plot_curves(curves, out, y=column, window=window)))


@cli.command("compile")
@click.argument("loops", nargs=-1)
@click.option("--jobs", type=click.IntRange(min=1), default=None, help="Processes compiling at once (default: the cores).")
def compile_kernels(loops, jobs):
    """Compile every loop's kernels once, ahead of use, in parallel processes (LOOPS: some of them; see --help).

    Loops: maze, cartpole, mountain_car, pitch, altitude, agent (train/evaluate), pursuit, garl. Loops already in
    the cache load in about a second.
    """
    from amrls.warmup import LOOPS, compile_all

    if any(name not in LOOPS for name in loops):
        _fail(f"unknown loop(s) {', '.join(n for n in loops if n not in LOOPS)}; choose from {', '.join(LOOPS)}")
    names = list(loops) or list(LOOPS)
    click.echo(f"amrls compile: {len(names)} loop(s), each in its own process; a cold cache takes about half a "
               "minute of CPU per loop", err=True)
    start = time.perf_counter()
    done = compile_all(names, jobs=jobs, echo=click.echo)
    click.echo(f"compiled in {time.perf_counter() - start:.0f} s wall, {sum(cpu for _, cpu, _ in done):.0f} s CPU")


@cli.command("results-pages")
@click.argument("results", type=click.Path(file_okay=False, exists=True, path_type=Path))
@click.option("--docs", type=click.Path(file_okay=False, path_type=Path), default=Path("docs/results"), show_default=True)
@click.option("--update", is_flag=True, help="Replace only the experiments RESULTS holds; keep the others' data.")
def results_pages(results, docs, update):
    """Write the docs' measured-beside-published pages from RESULTS (an `amrls reproduce --out` folder)."""
    from amrls.experiments.pages import write_pages

    written = write_pages(results, docs, update=update)
    click.echo(f"wrote {len(written)} files under {docs}")


@cli.command("clear-cache")
def clear_cache():
    """Delete numba's cached kernels of amrls (stale after a kernel is edited); the next run recompiles."""
    from amrls.utils.jit import clear_cache as clear

    removed = clear()
    click.echo(f"removed {len(removed)} numba cache file{'' if len(removed) == 1 else 's'}")


def main(argv=None) -> int:
    """Entry point: exits 2 with one line for every bad input, never a traceback.

    Python warnings raised on the way (e.g. Gymnasium's deprecation notices)
    are held back: after a failure the error line says it all; after success
    each is printed as one ``amrls: warning: …`` line.
    """
    with warnings.catch_warnings(record=True) as caught:
        code = _run(argv)
    if code == 0:
        for w in caught:
            click.echo(f"amrls: warning: {_one_line(w.message)}", err=True)
    return code


def _error(message) -> int:
    click.echo(f"amrls: error: {_one_line(message)}", err=True)
    return EXIT_USAGE


def _run(argv) -> int:
    try:
        cli.main(args=argv, prog_name="amrls", standalone_mode=False)
    except click.exceptions.NoArgsIsHelpError as exc:
        click.echo(exc.ctx.get_help() if exc.ctx else str(exc))
        return 0
    except click.UsageError as exc:
        return _error(exc.format_message())
    except click.ClickException as exc:
        _error(exc.format_message())
        return exc.exit_code
    except (click.exceptions.Abort, KeyboardInterrupt):  # click turns Ctrl-C into Abort
        click.echo("amrls: interrupted", err=True)
        return EXIT_INTERRUPTED
    except OSError as exc:  # unreadable/unwritable paths: --out, --save, --curve
        if exc.filename is not None and exc.strerror:
            return _error(f"{exc.filename}: {exc.strerror}")
        return _error(exc)
    except (ValueError, RuntimeError) as exc:
        return _error(exc)
    except MemoryError:
        return _error("out of memory; use a smaller feature map, fewer runs or fewer learners")
    except OverflowError as exc:  # a number too large for a setting, past the specs' own checks
        return _error(f"a setting is out of range: {exc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
