"""The folder rule of the tests (README "Layout", docs/design.md "Tests mirror the source"):

1. every folder tests/<dir> has a source counterpart (services/<dir>, or <dir> at the repository
   root holding source), or is one of the few declared folders that test no single part;
2. a C++ test of core code (its project includes, followed through the test helpers, are all
   services/core headers) sits in tests/core, and tests/core holds nothing else;
3. no shipped program is built from tests/: the programs there are test_* or bench-*, none is
   installed.

Pure file reading, no build needed; each rule is also run on a small made-up tree so that it is
known to fail."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# Test folders without a single source counterpart, and why.
NOT_MIRRORED = {
    "support": "helpers shared by several test folders (headers only, no tests)",
    "acceptance": "the whole pipeline (services + tools) against the paper's figures",
    "install": "the top-level install rules and build options (CMakeLists.txt, cmake/)",
}
# Files that break rule 2 in folders other work owns; the lead moves them. An entry that no longer
# breaks the rule fails the check (remove it then).
KNOWN_MISPLACED: dict[str, str] = {}
SOURCE_SUFFIXES = {".cpp", ".h", ".hpp", ".py", ".lcm"}
SKIP_DIRS = {"__pycache__", ".pytest_cache"}


def has_files(d: Path) -> bool:
    """Holds a file outside caches (a folder left with only __pycache__ is not a test folder)."""
    return any(f.is_file() and not SKIP_DIRS & set(f.relative_to(d).parts) for f in d.rglob("*"))


def source_counterpart(repo: Path, name: str) -> Path | None:
    for cand in (repo / "services" / name, repo / name):
        if cand.is_dir() and any(p.suffix in SOURCE_SUFFIXES for p in cand.rglob("*") if p.is_file()):
            return cand
    return None


def unmirrored_test_dirs(repo: Path) -> list[str]:
    bad = []
    for d in sorted(p for p in (repo / "tests").iterdir() if p.is_dir() and has_files(p)):
        if d.name in NOT_MIRRORED:
            continue
        if source_counterpart(repo, d.name) is None:
            bad.append(f"tests/{d.name}: no services/{d.name} or {d.name}/ with source; mirror the "
                       f"source tree (README, Layout) or declare it in NOT_MIRRORED with a reason")
    support = repo / "tests" / "support"
    if support.is_dir():
        for f in sorted(support.rglob("*")):
            if f.is_file() and (f.name.startswith("test_") or f.suffix not in {".h", ".hpp"}):
                bad.append(f"{f.relative_to(repo)}: tests/support holds helper headers only")
    return bad


INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)


def project_includes(path: Path, tests_root: Path, seen: set[Path] | None = None) -> set[str]:
    """The quoted includes of a test file that are not test helpers, with the helpers' own
    (a helper is a header found beside the file or in tests/support)."""
    seen = set() if seen is None else seen
    out: set[str] = set()
    for inc in INCLUDE.findall(path.read_text(errors="replace")):
        helper = next((c.resolve() for c in (path.parent / inc, tests_root / "support" / inc)
                       if c.is_file() and tests_root in c.resolve().parents), None)
        if helper is None:
            out.add(inc)
        elif helper not in seen:
            seen.add(helper)
            out |= project_includes(helper, tests_root, seen)
    return out


def is_core_include(inc: str) -> bool:
    return inc.startswith("reflex/core/")


def misplaced_tests(repo: Path) -> list[str]:
    tests = repo / "tests"
    bad = []
    for f in sorted(tests.rglob("test_*.cpp")):
        rel = f.relative_to(repo).as_posix()
        incs = project_includes(f, tests.resolve())
        core_only = bool(incs) and all(is_core_include(i) for i in incs)
        in_core = f.parent == tests / "core"
        if core_only and not in_core:
            bad.append(f"{rel}: tests core code only ({', '.join(sorted(incs))}); move it to tests/core")
        if in_core and not core_only:
            other = sorted(i for i in incs if not is_core_include(i)) or ["no project header"]
            bad.append(f"{rel}: in tests/core but includes {', '.join(other)}; core tests test "
                       f"services/core only, service-level tests go with their service")
    return bad


ADD_EXE = re.compile(r"add_executable\(\s*([^\s)]+)")
FOREACH = re.compile(r"foreach\(\s*(\w+)\s+([^)]*)\)")
INSTALL = re.compile(r"install\s*\(\s*TARGETS", re.I)


def executable_names(cmake_text: str) -> list[str]:
    """add_executable names, with foreach(t a b) ... add_executable(${t} ...) expanded."""
    loops = {v: items.split() for v, items in FOREACH.findall(cmake_text)}
    names = []
    for raw in ADD_EXE.findall(cmake_text):
        expanded = [raw]
        for var, items in loops.items():
            ref = "${%s}" % var
            if ref in raw:
                expanded = [n.replace(ref, i) for n in expanded for i in items]
        names += expanded
    return names


def shipped_programs_in_tests(repo: Path) -> list[str]:
    bad = []
    for cm in sorted((repo / "tests").rglob("CMakeLists.txt")):
        text = cm.read_text()
        if re.search(r"^\s*project\s*\(", text, re.M | re.I):
            continue  # a separate project built by a test (tests/install/downstream)
        rel = cm.relative_to(repo).as_posix()
        for name in executable_names(text):
            if not (name.startswith("test_") or name.startswith("bench-")):
                bad.append(f"{rel}: add_executable({name}): a program built from tests/ is test_* or "
                           f"bench-*; a shipped one lives with the source")
        if INSTALL.search(text):
            bad.append(f"{rel}: install(TARGETS ...) in tests/: shipped programs live with the source")
    return bad


def test_every_test_folder_mirrors_a_source_folder():
    bad = unmirrored_test_dirs(REPO)
    assert not bad, "\n".join(bad)


def test_core_tests_sit_in_tests_core():
    bad = [b for b in misplaced_tests(REPO) if b.split(":")[0] not in KNOWN_MISPLACED]
    assert not bad, "\n".join(bad)
    stale = [k for k in KNOWN_MISPLACED if not any(b.startswith(k + ":") for b in misplaced_tests(REPO))]
    assert not stale, f"no longer misplaced, remove from KNOWN_MISPLACED: {stale}"


def test_no_shipped_program_in_tests():
    bad = shipped_programs_in_tests(REPO)
    assert not bad, "\n".join(bad)


# The rules on a made-up tree: each one can fail.
@pytest.fixture
def tree(tmp_path: Path) -> Path:
    (tmp_path / "services/core/include/reflex/core").mkdir(parents=True)
    (tmp_path / "services/core/include/reflex/core/ekf.h").write_text("")
    (tmp_path / "services/detector").mkdir(parents=True)
    (tmp_path / "services/detector/detector_node.h").write_text("")
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs/notes.md").write_text("")
    for d in ("core", "detector", "support"):
        (tmp_path / "tests" / d).mkdir(parents=True)
    (tmp_path / "tests/support/synth.h").write_text('#include "reflex/core/ekf.h"\n')
    (tmp_path / "tests/core/test_ekf.cpp").write_text('#include "synth.h"\n')
    (tmp_path / "tests/detector/test_node.cpp").write_text(
        '#include "detector_node.h"\n#include "synth.h"\n')
    (tmp_path / "tests/detector/CMakeLists.txt").write_text("add_executable(test_detector x.cpp)\n")
    return tmp_path


def test_rules_pass_on_a_mirrored_tree(tree: Path):
    assert unmirrored_test_dirs(tree) == []
    assert misplaced_tests(tree) == []
    assert shipped_programs_in_tests(tree) == []
    assert project_includes(tree / "tests/core/test_ekf.cpp", (tree / "tests").resolve()) == {
        "reflex/core/ekf.h"}


def test_a_folder_without_source_fails(tree: Path):
    (tree / "tests/docs").mkdir()  # docs/ exists but holds no source
    (tree / "tests/docs/test_notes.py").write_text("")
    (tree / "tests/gone/__pycache__").mkdir(parents=True)  # a moved folder's leftover: ignored
    (tree / "tests/gone/__pycache__/test_gone.pyc").write_text("")
    (tree / "tests/support/test_x.cpp").write_text("")
    bad = unmirrored_test_dirs(tree)
    assert len(bad) == 2 and bad[0].startswith("tests/docs:") and "helper headers only" in bad[1]


def test_a_core_test_outside_tests_core_fails(tree: Path):
    (tree / "tests/detector/test_ekf2.cpp").write_text('#include "synth.h"\n')  # core via the helper
    (tree / "tests/core/test_node2.cpp").write_text('#include "detector_node.h"\n')
    bad = misplaced_tests(tree)
    assert [b.split(":")[0] for b in bad] == ["tests/core/test_node2.cpp", "tests/detector/test_ekf2.cpp"]


def test_a_shipped_program_in_tests_fails(tree: Path):
    (tree / "tests/core/CMakeLists.txt").write_text(
        "add_executable(reflex-model-check model_check.cpp)\ninstall(TARGETS reflex-model-check)\n")
    bad = shipped_programs_in_tests(tree)
    assert len(bad) == 2 and "reflex-model-check" in bad[0] and "install" in bad[1]
    assert executable_names("foreach(t a b)\nadd_executable(${t} ${t}.cpp)\n"
                            "add_executable(test_c_${t} x.cpp)") == ["a", "b", "test_c_a", "test_c_b"]
