"""The man pages document the code as it is: every deck key (walked from the pydantic models)
with its default and range, every command and long option of the CLI, and both pages render
without groff warnings."""
import math
import re
import shutil
import subprocess
import typing
from pathlib import Path

import pytest
from pydantic import BaseModel
from pydantic_core import PydanticUndefined

import typer.main

import cratersim.cli
from cratersim.deck import Deck

ROOT = Path(__file__).resolve().parents[2]
MAN1 = ROOT / "man" / "cratersim.1"
MAN5 = ROOT / "man" / "cratersim-deck.5"


def plain(src: str) -> str:
    """Roff source with the escapes used in these pages turned into plain text."""
    src = re.sub(r"\\f[BIRP]", "", src)
    return (src.replace("\\-", "-").replace("\\(dq", '"').replace("\\(bu", "*")
            .replace("\\e", "\\").replace("\\&", ""))


# ---- deck models -----------------------------------------------------------------------

def _model_in(ann):
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    for a in typing.get_args(ann):
        m = _model_in(a)
        if m is not None:
            return m
    return None


def _container(ann) -> str:
    """How a model-typed field nests: 'table', 'dict' (tables by NAME) or 'array' (of tables)."""
    origin = typing.get_origin(ann)
    if origin is dict:
        return "dict"
    if origin is list:
        return "array"
    for a in typing.get_args(ann):
        if typing.get_origin(a) in (dict, list):
            return _container(a)
    return "table"


def deck_tables():
    """{table id: model} for every model reachable from Deck; '' is the top level.
    Table ids as the page heads its sections: 'box', 'materials.NAME', 'contact.pairs'."""
    out = {"": Deck}

    def walk(model, prefix):
        for name, field in model.model_fields.items():
            sub = _model_in(field.annotation)
            if sub is None:
                continue
            tid = f"{prefix}.{name}" if prefix else name
            if _container(field.annotation) == "dict":
                tid += ".NAME"
            out[tid] = sub
            walk(sub, tid)

    walk(Deck, "")
    return out


def scalar_fields():
    """(table id, key, FieldInfo) for every field that is not itself a table."""
    rows = []
    for tid, model in deck_tables().items():
        for name, field in model.model_fields.items():
            if _model_in(field.annotation) is not None and not (tid and _container(field.annotation) == "array"):
                continue
            rows.append((tid, name, field))
    return rows


def parse_deck_page():
    """{table id: {key: {'Default': str, 'Range': str, ...}}} from the TABLES AND KEYS section."""
    lines = plain(MAN5.read_text()).splitlines()
    tables: dict[str, dict[str, dict[str, str]]] = {}
    in_keys = False
    table = None
    key = None
    i = 0
    while i < len(lines):
        ln = lines[i]
        if ln.startswith(".SH"):
            in_keys = ln.split(None, 1)[1].strip().strip('"') == "TABLES AND KEYS"
            table = key = None
        elif in_keys and ln.startswith(".SS"):
            head = ln[3:].strip().strip('"')
            m = re.match(r"^\[+([^\]]+)\]+$", head)
            table = m.group(1) if m else ""
            assert table not in tables, f"table {table!r} documented twice"
            tables[table] = {}
            key = None
        elif in_keys and table is not None and ln.startswith(".TP"):
            nxt = lines[i + 1]
            assert nxt.startswith(".B "), f"line {i + 2}: a key's tag must be '.B key': {nxt!r}"
            key = nxt[3:].strip()
            assert key not in tables[table], f"[{table}] {key} documented twice"
            tables[table][key] = {}
            i += 1
        elif key is not None:
            m = re.match(r"^(Type|Unit|Default|Range|Required):\s*(.*)$", ln)
            if m:
                tables[table][key][m.group(1)] = m.group(2).strip()
        i += 1
    return tables


PAGE = parse_deck_page()


def test_every_table_of_the_models_has_a_section():
    want = set(deck_tables())
    assert want <= set(PAGE), f"tables without a section in {MAN5.name}: {sorted(want - set(PAGE))}"
    assert set(PAGE) <= want, f"sections for tables the models do not have: {sorted(set(PAGE) - want)}"


@pytest.mark.parametrize("tid,name,field", scalar_fields(),
                         ids=[f"{t or 'top'}.{n}" for t, n, _ in scalar_fields()])
def test_every_key_is_documented_with_its_default(tid, name, field):
    doc = PAGE.get(tid, {}).get(name)
    assert doc is not None, f"[{tid}] {name} is not documented in {MAN5.name}"
    assert "Type" in doc, f"[{tid}] {name}: no 'Type:' line"
    if field.is_required():
        assert doc.get("Required") == "yes", f"[{tid}] {name} is required: expected 'Required: yes'"
        assert "Default" not in doc, f"[{tid}] {name} is required but documents a default"
        return
    assert "Default" in doc, f"[{tid}] {name}: no 'Default:' line"
    text = doc["Default"].split(" (", 1)[0].strip()
    default = field.get_default(call_default_factory=True)
    if default is None or default == []:
        assert text == "none", f"[{tid}] {name}: default is {default!r}, page says {text!r}"
    elif isinstance(default, bool):
        assert text == str(default).lower(), f"[{tid}] {name}: default {default!r}, page says {text!r}"
    elif isinstance(default, (int, float)):
        assert math.isclose(float(text), float(default), rel_tol=1e-12, abs_tol=0.0), \
            f"[{tid}] {name}: default {default!r}, page says {text!r}"
    elif isinstance(default, str):
        assert text == f'"{default}"', f"[{tid}] {name}: default {default!r}, page says {text!r}"
    else:  # pragma: no cover - a new kind of default: document it and extend this test
        pytest.fail(f"[{tid}] {name}: default {default!r} of a kind this test does not check")


def _is_number(ann) -> bool:
    if ann in (int, float):
        return True
    return any(_is_number(a) for a in typing.get_args(ann))


def _expected_range(field):
    lo = hi = None
    for m in field.metadata:
        for attr, op in (("gt", "<"), ("ge", "<=")):
            if getattr(m, attr, None) is not None:
                lo = (getattr(m, attr), op)
        for attr, op in (("lt", "<"), ("le", "<=")):
            if getattr(m, attr, None) is not None:
                hi = (getattr(m, attr), op)
    f = lambda v: format(v, "g")
    if lo and hi:
        return f"{f(lo[0])} {lo[1]} x {hi[1]} {f(hi[0])}"
    if lo:
        return f"x {lo[1].replace('<', '>')} {f(lo[0])}"
    if hi:
        return f"x {hi[1]} {f(hi[0])}"
    return None


@pytest.mark.parametrize("tid,name,field", scalar_fields(),
                         ids=[f"{t or 'top'}.{n}" for t, n, _ in scalar_fields()])
def test_numeric_keys_document_unit_and_range(tid, name, field):
    doc = PAGE.get(tid, {}).get(name, {})
    if _is_number(field.annotation):
        assert "Unit" in doc, f"[{tid}] {name}: numeric key without a 'Unit:' line"
    want = _expected_range(field)
    if want is not None:
        got = doc.get("Range", "")
        assert got.startswith(want), f"[{tid}] {name}: range {want!r} in the model, page says {got!r}"


# ---- command line ----------------------------------------------------------------------

def test_every_command_and_long_option_is_in_the_page():
    text = plain(MAN1.read_text())
    group = typer.main.get_command(cratersim.cli.app)
    commands = group.commands
    assert set(commands) == {"check", "deposit", "impact", "restart", "analyse", "demo", "verify",
                             "import", "export"}
    missing = []
    for name, cmd in commands.items():
        if not re.search(rf"^\.SS {re.escape(name)}\b", text, re.M):
            missing.append(f"command {name} (no '.SS {name}' section)")
        # the command's own section must list each of its long options
        m = re.search(rf"^\.SS {re.escape(name)}\b(.*?)(?=^\.S[SH] )", text, re.M | re.S)
        section = m.group(1) if m else ""
        synopsis = text.split(".SH DESCRIPTION")[0]
        found = lambda o, where: re.search(rf"(?<![\w-]){re.escape(o)}(?![\w-])", where)
        if not found(f"cratersim {name}", synopsis.replace(".B cratersim ", "cratersim ")):
            missing.append(f"command {name} (SYNOPSIS)")
        opts = ["--help"]
        for p in cmd.params:
            if getattr(p, "param_type_name", "") != "option":
                continue
            names = list(p.opts) + list(p.secondary_opts)
            longs = [o for o in names if o.startswith("--")]
            opts += longs
            # SYNOPSIS may give the short form of an option that has one
            if not any(found(o, synopsis) for o in names):
                missing.append(f"{name} {'/'.join(names)} (SYNOPSIS)")
        for o in opts:
            if not found(o, section):
                missing.append(f"{name} {o}")
    assert not missing, f"not documented in {MAN1.name}: {missing}"


def test_required_sections_are_present():
    text = MAN1.read_text()
    for sec in ("NAME", "SYNOPSIS", "DESCRIPTION", "COMMANDS", "DECKS", "FILES", "DEFINITIONS",
                "ENVIRONMENT", "EXIT STATUS", "EXAMPLES", "SEE ALSO"):
        assert re.search(rf'^\.SH "?{sec}"?$', text, re.M), f"{MAN1.name}: no {sec} section"
    for var in ("NUMBA_CACHE_DIR", "NUMBA_NUM_THREADS", "CRATERSIM_DEBUG"):
        assert var in text
    from cratersim import errors
    codes = {0, 130} | {c.exit_code for c in vars(errors).values()
                        if isinstance(c, type) and issubclass(c, errors.CratersimError)}
    exit_sec = re.search(r"^\.SH EXIT STATUS$(.*?)^\.SH ", text, re.M | re.S).group(1)
    for c in codes:
        assert re.search(rf"^\.B {c}$", exit_sec, re.M), f"exit status {c} is not documented"
    from cratersim.deck import INHERITED_FROM_BED
    deck_text = plain(MAN5.read_text())
    for t in INHERITED_FROM_BED:
        assert re.search(rf"\b{t}\b", deck_text.split(".SH BED DECKS AND IMPACT DECKS")[1].split(".SH ")[0])


# ---- rendering -------------------------------------------------------------------------

@pytest.mark.skipif(shutil.which("groff") is None, reason="groff is not installed")
@pytest.mark.parametrize("page", [MAN1, MAN5], ids=lambda p: p.name)
def test_page_renders_without_warnings(page):
    r = subprocess.run(["groff", "-man", "-Tutf8", "-ww", "-z", str(page)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stderr.strip() == "", f"groff warnings for {page.name}:\n{r.stderr}"
