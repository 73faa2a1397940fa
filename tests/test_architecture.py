"""The package's shape: the pipeline's stages import only stages before them, nothing imports the
command line, there is no import circle, and the README's Python example runs as written."""

from __future__ import annotations

import ast
import pydoc
import re
from pathlib import Path

import comorph

SOURCE = Path(comorph.__file__).parent
README = Path(__file__).parents[1] / "README.md"

# The stages in pipeline order; a module may import its own stage and any stage before it.
# Top-level modules (spec, errors, version, examples, pipeline, run) take the place of the stage
# they serve.
STAGES = ["version", "errors", "spec", "examples", "model", "plan", "problem", "pipeline", "solve", "baselines", "record", "export", "replay", "verify", "view", "run", "editor", "study", "cli"]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SOURCE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> dict[str, set[str]]:
    """Every comorph module and the comorph modules it imports, at any depth of its code (an
    import inside a function counts: it runs, and a circle through it is still a circle)."""
    modules = {module_name(p): p for p in SOURCE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module and node.module.split(".")[0] == "comorph":
                targets.add(node.module)
                targets.update(f"{node.module}.{alias.name}" for alias in node.names if f"{node.module}.{alias.name}" in modules)
            elif isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names if alias.name.split(".")[0] == "comorph")
        graph[name] = {t for t in targets if t in modules and t != name}
    return graph


def stage(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1:
        return "package"
    return "cli" if parts[1] == "__main__" else parts[1]  # `python -m comorph` is the command line


def find_circle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle as a list of modules, or None (depth-first search, iterative)."""
    state: dict[str, int] = {}  # 1 on the current path, 2 done
    for root in sorted(graph):
        if state.get(root):
            continue
        path, stack = [root], [iter(sorted(graph[root]))]
        state[root] = 1
        while stack:
            target = next(stack[-1], None)
            if target is None:
                state[path.pop()] = 2
                stack.pop()
            elif state.get(target) == 1:
                return path[path.index(target) :] + [target]
            elif not state.get(target):
                state[target] = 1
                path.append(target)
                stack.append(iter(sorted(graph[target])))
    return None


def test_the_circle_finder_finds_a_planted_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert find_circle(graph) == ["a", "b", "c", "a"]
    assert find_circle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) is None


def test_there_is_no_import_circle():
    circle = find_circle(import_graph())
    assert circle is None, "import circle: " + " -> ".join(circle)


def test_stages_import_only_earlier_stages():
    """Data flows one way: spec -> model -> plan -> problem -> solve -> record -> export -> replay -> view -> cli."""
    order = {name: k for k, name in enumerate(STAGES)}
    upward = []
    for module, targets in import_graph().items():
        if stage(module) == "package":
            continue  # comorph/__init__ re-exports the public names of every stage
        for target in targets:
            if stage(target) == "package" or order[stage(target)] > order[stage(module)]:
                upward.append(f"{module} imports {target}")
    assert not upward, "\n".join(upward)


def test_nothing_outside_the_command_line_imports_it():
    offenders = [f"{m} imports {t}" for m, targets in import_graph().items() for t in targets if stage(t) == "cli" and stage(m) != "cli"]
    assert not offenders, offenders


def test_every_stage_has_a_package_docstring_saying_what_it_may_import():
    for package in SOURCE.iterdir():
        init = package / "__init__.py"
        if package.is_dir() and init.is_file():
            doc = ast.get_docstring(ast.parse(init.read_text()))
            assert doc and "import" in doc, f"{package.name}/__init__.py: say what the package owns and what it may import"


def test_help_shows_the_pipeline_and_the_run_api():
    text = pydoc.render_doc(comorph, renderer=pydoc.plaintext)
    assert "spec (YAML) -> model/" in text and "comorph.Run.from_spec" in text and "run.report()" in text
    for name in comorph.__all__:
        assert hasattr(comorph, name), name


def readme_python_example() -> str:
    section = README.read_text().split("## Python API", 1)[1]
    match = re.search(r"```python\n(.*?)```", section, re.S)
    assert match, "README: the Python API section has no ```python block"
    return match.group(1)


def test_the_readme_python_example_runs_as_written(tmp_path, monkeypatch):
    """The README's Python section, run as a user would, from the repository root."""
    monkeypatch.chdir(README.parent)
    code = readme_python_example().replace('"runs/', f'"{tmp_path}/runs/')
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    run = namespace["run"]
    assert run.peak_actuator_force() < run.peak_actuator_force(run.x_initial)  # the example lowered the peak
    assert (run.directory / "result.json").is_file() and (run.directory / "report.html").is_file()
    again = comorph.Run.load(run.directory)
    assert again.design == run.design
