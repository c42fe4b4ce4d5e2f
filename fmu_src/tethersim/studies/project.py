"""The project's models folder and its own FMUs: where they are, whether they must be (re)built, and
building them, as `tethersim run`, the studies and `tethersim build` need it.

Above the master and the FMU build (tethersim.fmus.build, imported only when a build is needed, so that a
host without it still runs the FMUs that are there); below the studies and the CLI.
"""
from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["MODELS_ENV", "models_dir", "packaged_models", "fmubuild_module", "build", "stale", "ensure_built",
           "read_system_building_ours"]


#: Environment variable naming the models folder of an installed package (default: a user cache).
MODELS_ENV = "TETHERSIM_MODELS"


#: The models/ of a source checkout (absent, or without the systems, in an installed package).
_REPO_MODELS = Path(__file__).resolve().parents[3] / "models"


def _in_checkout() -> bool:
    return (_REPO_MODELS / "Hovering.ssd").is_file()


def models_dir() -> Path:
    """The models folder: the repository's models/ in a source checkout; in an installed package a
    writable copy of the packaged systems, parameter sets and manoeuvre tables (packaged_models), where
    the FMUs are then built."""
    return _REPO_MODELS if _in_checkout() else packaged_models()


def _models_source() -> Path:
    """The systems, parameter sets and tables this tethersim carries: the checkout's models/, else the
    wheel's data package tethersim/_models."""
    return _REPO_MODELS if _in_checkout() else Path(__file__).resolve().parents[1] / "_models"


def packaged_models(target: Path | None = None) -> Path:
    """The package's systems, parameter sets and manoeuvre tables (tethersim/_models of the wheel) copied
    to `target` (default: $TETHERSIM_MODELS, else ~/.cache/tethersim/<version>/models, or
    $XDG_CACHE_HOME/...); files already there with the same contents are left alone, so the FMUs built
    beside them stay. Returns the folder."""
    import os

    from .. import __version__

    if target is None:
        env = os.environ.get(MODELS_ENV)
        cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
        target = Path(env) if env else cache / "tethersim" / __version__ / "models"
    source = _models_source()
    for path in source.rglob("*"):
        if path.is_file() and path.suffix in (".ssd", ".ssv", ".csv", ".json"):
            dest = Path(target) / path.relative_to(source)
            data = path.read_bytes()
            if not dest.is_file() or dest.read_bytes() != data:
                dest.parent.mkdir(parents=True, exist_ok=True)
                dest.write_bytes(data)
    return Path(target)


def fmubuild_module():
    """tethersim.fmus.build, or ConfigurationError (one line) where it cannot be imported."""
    try:
        from ..fmus import build as fmubuild
    except ImportError as e:
        from ..master import ConfigurationError
        raise ConfigurationError(f"cannot build the FMUs: tethersim.fmus.build is not available ({e})") from None
    return fmubuild


def build(function_name: str, out_dir: Path, validate: bool = True):
    """Call fmubuild.<function_name>(out_dir) (build_all: the three FMUs, build_optional: those whose host
    package or compiler is here), and write the OSP model descriptions of the tether models beside the FMUs
    built (interop.tether); a failed build becomes one ConfigurationError line."""
    from ..fmus.cbuild import CFmuBuildError
    from ..interop.tether import write_tether_descriptions
    from ..master import ConfigurationError

    fmubuild = fmubuild_module()
    try:
        built = getattr(fmubuild, function_name)(out_dir, **({} if validate else {"validate": False}))
    except (fmubuild.FmuBuildError, CFmuBuildError) as e:
        lines = str(e).strip().splitlines() or [type(e).__name__]
        more = f" (and {len(lines) - 1} more lines; run build_fmu.py to see them)" if len(lines) > 1 else ""
        raise ConfigurationError(f"building the FMUs failed: {lines[0].strip()}{more}") from None
    paths = built[0] if isinstance(built, tuple) else built     # build_optional: (paths, skipped lines)
    write_tether_descriptions(paths)
    return built


def stale(out_dir: Path, fmus: list[Path]) -> bool:
    """Whether the FMUs of a models/ system must be (re)built: missing, or fmubuild's own
    judgement if it offers one (needs_build(out_dir) -> bool), else older than any of the sources
    fmubuild lists for them (SPECS[i].sources())."""
    from ..master import MasterError

    if any(not f.is_file() for f in fmus):
        return True
    try:
        fmubuild = fmubuild_module()
    except MasterError:
        return False    # cannot build here: run what is there
    judge = getattr(fmubuild, "needs_build", None)
    if judge is not None:
        return bool(judge(out_dir))
    specs = getattr(fmubuild, "SPECS", ())
    sources = [Path(p) for spec in specs for p in spec.sources()] or \
        list(Path(__file__).resolve().parents[2].rglob("*.py"))
    newest = max((p.stat().st_mtime for p in sources if p.is_file()), default=0.0)
    return min(f.stat().st_mtime for f in fmus) < newest


def ensure_built(models: Path, systems) -> None:
    """Build the FMUs the systems use into `models` when missing or stale (the mechanism of `run`)."""
    fmus = sorted({c.source for s in systems for c in s.components.values()})
    if stale(models, fmus):
        print(f"building the FMUs into {models} ...", file=sys.stderr)
        build("build_all", models)


def read_system_building_ours(path: Path | None, default_system: str, models: Path | None = None):
    """(path, SystemDescription) of `path` (default: <models>/<default_system>); for a system of the
    models folder (`models`, filled with our systems first if it lacks them; default models_dir()) its
    FMUs are ours, so they are built there first when missing or stale."""
    from ..master import read_system

    folder = models_dir() if models is None else packaged_models(Path(models))
    system_path = folder / default_system if path is None else path
    system = read_system(system_path)
    if system_path.resolve().parent == folder.resolve():
        fmus = [c.source for c in system.components.values()]
        if stale(system_path.parent, fmus):
            print(f"building the FMUs into {system_path.parent} ...", file=sys.stderr)
            build("build_all", system_path.parent)
    return system_path, system
