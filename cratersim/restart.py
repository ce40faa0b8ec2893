"""`cratersim restart CKPT`: continue a stage from its checkpoint, needing nothing else."""
from __future__ import annotations

import tomllib

from .deck import validate
from .errors import FileFormatError
from .io.files import read_checkpoint


def restart(path, console, until=None):
    ck = read_checkpoint(path)
    stage = ck.attrs.get("stage")
    text = ck.attrs["deck"]
    try:
        deck = validate(tomllib.loads(text), f"{path} (stored deck)")
    except Exception:
        ck.close()
        raise
    console.print(f"restart: {stage} from {path} at t = {float(ck['state'].attrs['t0']) + (int(ck['state'].attrs['step']) - int(ck['state'].attrs['step0'])) * float(ck['state'].attrs['dt']):.6g} s")
    if stage == "deposit":
        from .stages.deposit import resume_deposit
        return resume_deposit(ck, deck, text, path, console, until=until)
    if stage == "impact":
        from .stages.impact import resume_impact
        return resume_impact(ck, deck, text, path, console, until=until)
    ck.close()
    raise FileFormatError(f"{path}: unknown stage {stage!r} in checkpoint")
