"""The library of solved cases used as initial guesses (warm start).

One ``<activity>.npz`` per activity: the healthy solution at the reference body (1.75 m, 75 kg),
each phase on its normalised node times 0..1, written by ``python -m worker.engine.predictive.make_guesses``.
``load`` interpolates it onto any mesh; the NLP's bounds then clip it to the condition.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

FOLDER = Path(__file__).resolve().parent


def path_for(activity: str) -> Path:
    return FOLDER / f"{activity}.npz"


def save(activity: str, blocks: dict[str, np.ndarray], phase_names: list[str],
         node_fractions: list[np.ndarray], activation_names: tuple[str, ...]) -> Path:
    data = {k: v for k, v in blocks.items() if any(k.startswith(f"{p}_") for p in phase_names)}
    for name, fractions in zip(phase_names, node_fractions):
        data[f"{name}_s"] = np.asarray(fractions)
    data["phase_names"] = np.array(phase_names)
    data["activation_names"] = np.array(activation_names)
    path = path_for(activity)
    np.savez_compressed(path, **data)
    return path


def load(activity: str, phase_names: list[str], node_fractions: list[np.ndarray],
         activation_names: tuple[str, ...]) -> dict[str, np.ndarray] | None:
    """Guess values per decision block on the requested mesh, or None without a stored case."""
    path = path_for(activity)
    if not path.exists():
        return None
    with np.load(path) as stored:
        if list(stored["phase_names"]) != phase_names:
            return None
        stored_names = list(stored["activation_names"])
        values: dict[str, np.ndarray] = {}
        for name, s_new in zip(phase_names, node_fractions):
            s_old = stored[f"{name}_s"]
            for key in ("q", "qd", "qdd", "a", "fx"):
                block = stored[f"{name}_{key}"]
                if key == "a":
                    block = _match_activations(block, stored_names, activation_names)
                values[f"{name}_{key}"] = np.vstack([np.interp(s_new, s_old, row) for row in block])
            values[f"{name}_T"] = stored[f"{name}_T"]
    return values


def _match_activations(block: np.ndarray, stored: list[str], wanted: tuple[str, ...]) -> np.ndarray:
    index = {n: i for i, n in enumerate(stored)}
    rows = [block[index[n]] if n in index else np.full(block.shape[1], 0.1) for n in wanted]
    return np.vstack(rows)
