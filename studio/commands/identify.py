"""``pstudio identify``: periodic subspace identification from u/y records.

:func:`run` reads the records (``.npz``: ``u``, ``y`` or ``u0, y0, u1, y1, ...``),
identifies a discrete periodic model (:func:`periodic.identification.subspace.identify`;
Verhaegen & Yu 1995, Brillante et al. 2016, eqs 3.1--3.7), writes the model and the
singular-value plot and returns the JSON document of DESIGN.md (``order``,
``singular_values``, ``floquet``, ``fit``, ``model``); :func:`print_result` prints the
human summary.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["run", "print_result"]


def run(data, period: int, order: int | None = None, *, decimate: int | None = None, out=".") -> dict:
    """Identify a periodic model of ``period`` samples from the records in ``data``.

    Parameters
    ----------
    data : path
        The records file (:func:`periodic.identification.subspace.load_records`).
    period : int
        Samples per period in the data.
    order : int, optional
        Model order (default: from the singular-value gap).
    decimate : int, optional
        Keep every ``decimate``-th sample (anti-alias filtered).
    out : path
        Folder of ``<stem>_model.npz`` and ``<stem>_singular_values.png``.
    """
    from periodic.identification.subspace import identify, load_records, plot_singular_values, save_model

    records = load_records(data)
    result = identify(records.u, records.y, period, order, decimate=decimate, phase=records.phase)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    stem = Path(data).stem
    doc = result.as_dict()
    doc["model"] = str(save_model(result.system, out / f"{stem}_model.npz"))
    doc["plot"] = str(plot_singular_values(result, out / f"{stem}_singular_values.png"))
    return doc


def print_result(r: dict) -> None:
    """Human summary of an ``identify`` document."""
    print(f"identified order {r['order']} (period {r['period']}), normalized output error {r['fit']:.3e}")
    fl = r["floquet"]
    print(f"model spectral radius {fl['spectral_radius']:.8g} -> {'stable' if fl['stable'] else 'UNSTABLE'}")
    print(f"model written to {r['model']}; singular values plotted in {r['plot']}")
