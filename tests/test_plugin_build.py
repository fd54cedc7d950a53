"""Building and caching of the lubrication plugin (pastex.engine.plugin)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import pytest

from pastex.engine import plugin
from pastex.errors import RunFailed


@pytest.fixture
def sources(tmp_path, monkeypatch):
    """A private copy of the plugin sources and an empty cache."""
    src = tmp_path / "src"
    src.mkdir()
    for name in (*plugin.SOURCES, *plugin.HEADERS):
        shutil.copy(plugin.source_dir() / name, src / name)
    monkeypatch.setattr(plugin, "_SOURCE_DIR", src)
    cache = tmp_path / "cache"
    monkeypatch.setenv("PASTEX_CACHE_DIR", str(cache))
    return src, cache


def test_cached_build_is_reused_and_source_change_rebuilds(sources, monkeypatch):
    src, cache = sources
    first = plugin.ensure_plugin()
    assert first.parent == cache and first.exists()
    stamp = first.stat().st_mtime_ns

    def no_compile(*args, **kwargs):
        raise AssertionError("recompiled although the cache is valid")

    real_compile = plugin._compile
    monkeypatch.setattr(plugin, "_compile", no_compile)
    again = plugin.ensure_plugin()
    assert again == first and again.stat().st_mtime_ns == stamp
    assert plugin.load_commands() == [f"plugin load {first}"]

    # a changed source changes the key and builds a second library
    with open(src / "pair_lubricate_pastex.cpp", "a") as fh:
        fh.write("\n// changed\n")
    monkeypatch.setattr(plugin, "_compile", real_compile)
    rebuilt = plugin.ensure_plugin()
    assert rebuilt != first and rebuilt.exists() and first.exists()
    # no temporary files are left behind
    libs = sorted(p.suffix for p in cache.iterdir() if not p.name.startswith("."))
    assert libs == [".so", ".so"]


def test_key_depends_on_sources_and_compiler(sources):
    src, _ = sources
    key = plugin.build_key()
    with open(src / "pair_lubricate_pastex.h", "a") as fh:
        fh.write("\n")
    assert plugin.build_key() != key
    assert len(key) == 16


def test_compile_error_is_reported_with_compiler_output(sources):
    src, _ = sources
    with open(src / "pair_lubricate_pastex.cpp", "a") as fh:
        fh.write("\nthis is not C++;\n")
    with pytest.raises(RunFailed) as info:
        plugin.ensure_plugin()
    message = str(info.value)
    assert "compiling the pastex LAMMPS plugin failed" in message
    assert "error" in message and "pair_lubricate_pastex.cpp" in message


def test_missing_compiler_is_a_clear_error(sources, monkeypatch):
    monkeypatch.setenv("CXX", "/nonexistent/g++")
    with pytest.raises(RunFailed, match="CXX"):
        plugin.ensure_plugin()
    monkeypatch.delenv("CXX")
    monkeypatch.setenv("PATH", "")
    with pytest.raises(RunFailed, match="no C\\+\\+ compiler found"):
        plugin.ensure_plugin()


def test_concurrent_first_use_builds_once(tmp_path):
    """Two processes starting at once on an empty cache both get the plugin."""
    env = dict(os.environ, PASTEX_CACHE_DIR=str(tmp_path))
    code = "from pastex.engine.plugin import ensure_plugin; print(ensure_plugin())"
    procs = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1] for o in outs]
    paths = {o[0].strip() for o in outs}
    assert len(paths) == 1
    libs = [p for p in tmp_path.iterdir() if not p.name.startswith(".")]
    assert len(libs) == 1 and libs[0].suffix == ".so"


def test_plugin_loads_and_registers_the_pair_style(tmp_path, monkeypatch):
    monkeypatch.setenv("PASTEX_CACHE_DIR", str(tmp_path))
    from pastex.engine.lmp import new_lammps

    lmp = new_lammps()
    try:
        for cmd in plugin.load_commands():
            lmp.command(cmd)
        assert lmp.has_style("pair", plugin.PAIR_STYLE)
    finally:
        lmp.close()
