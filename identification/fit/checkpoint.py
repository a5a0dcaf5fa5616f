"""Checkpoints of a fit: stage results on disk, the fingerprint that keys them, derived seeds, provenance.

A fit (:func:`identification.fit.procedure.identify`,
:func:`identification.fit.snr.identify_snr`) writes each finished stage to
``<checkpoint>/<stage>.json`` with the :func:`fingerprint` of its data,
settings and seed (:class:`Checkpoint`); a later call with the same
fingerprint reloads the stage instead of recomputing it, so an interrupted
fit resumes and gives the same numbers as an uninterrupted one.  Each stage
draws its random numbers from its own stream, :func:`derived_seed` of the
user's seed.  A Box-Jenkins noise model is checkpointed as its polynomials
and restored as a :class:`RestoredNoiseModel`.  :func:`software_versions`
records the versions of the packages a result was computed with.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from steerfeel.files import atomic_write_json

__all__ = ["VERSIONED_PACKAGES", "Checkpoint", "RestoredNoiseModel", "derived_seed", "fingerprint", "software_versions"]

VERSIONED_PACKAGES = ("steerfeel", "numpy", "scipy", "control", "casadi", "deap")
"""tuple of str: the packages whose versions a fit result records (:func:`software_versions`)."""


def derived_seed(seed, *key) -> int:
    """A seed of its own for one stage of a fit, derived from the user's seed.

    Parameters
    ----------
    seed : int
        The user's seed.
    *key : int
        The stage (``1`` .. ``4`` for the steps, ``20 + n`` for trial
        ``n``'s set, ``30`` for the SNR re-identification).

    Returns
    -------
    int
        A non-negative 31-bit integer: the first word of
        ``numpy.random.SeedSequence([seed, *key])``, shifted right by one.
    """
    return int(np.random.SeedSequence([int(seed), *key]).generate_state(1)[0] >> 1)


def fingerprint(records, config, seed) -> str:
    """SHA-256 of a fit's data, settings and seed: the key of its checkpoints.

    Parameters
    ----------
    records : dict of int to steerfeel.TrialData
        The prepared records, by trial number (their ``r``, ``T_d``,
        ``F_y``, ``M_z`` and ``theta_sw``, sample period [s] and
        experiment hash enter).
    config : identification.fit.config.FitConfig
        The settings (their :meth:`to_dict`).
    seed : int
        The user's seed.

    Returns
    -------
    str
        Hexadecimal digest.
    """
    h = hashlib.sha256()
    for n in sorted(records):
        rec = records[n]
        for sig in ("r", "T_d", "F_y", "M_z", "theta_sw"):
            if sig in rec:
                h.update(np.ascontiguousarray(rec[sig], dtype=float).tobytes())
        h.update(repr((n, rec.dt)).encode())
        h.update(str((rec.metadata.get("experiment") or {}).get("hash")).encode())
    h.update(json.dumps(config.to_dict(), sort_keys=True, default=str).encode())
    h.update(str(seed).encode())
    return h.hexdigest()


class Checkpoint:
    """Stage results on disk, keyed by a fingerprint of data, settings and seed.

    Parameters
    ----------
    directory : str or os.PathLike or None
        Where the stages are written (created when the first is saved);
        None: nothing is saved or loaded.
    fingerprint : str
        The key (:func:`fingerprint`); a stage saved under another key is
        not loaded.

    Attributes
    ----------
    dir : pathlib.Path or None
    fingerprint : str
    """

    def __init__(self, directory, fingerprint):
        self.dir = None if directory is None else Path(directory)
        self.fingerprint = fingerprint

    def load(self, stage):
        """The saved value of ``stage`` (JSON data), or None when absent, unreadable or of another fingerprint."""
        if self.dir is None:
            return None
        path = self.dir / f"{stage}.json"
        if not path.exists():
            return None
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            return None
        return data["value"] if data.get("fingerprint") == self.fingerprint else None

    def save(self, stage, value) -> None:
        """Write ``value`` (JSON-serialisable) as ``stage``, atomically; nothing without a directory."""
        if self.dir is not None:
            atomic_write_json(
                self.dir / f"{stage}.json", {"fingerprint": self.fingerprint, "value": value}, parents=True
            )


class RestoredNoiseModel:
    """A Box-Jenkins noise model restored from a checkpoint (prewhiten and simulate only).

    Parameters
    ----------
    d : dict
        The checkpointed summary: ``B``, ``F``, ``C``, ``D`` (polynomial
        coefficients), ``delays`` [samples] and ``noise_variance`` [rad^2]
        (:func:`identification.fit.procedure.box_jenkins_summary`).

    Attributes
    ----------
    noise_variance : float
        Variance of the white noise driving the noise model [rad^2].
    """

    def __init__(self, d):
        from identification.estimator.boxjenkins import BoxJenkinsResult

        self._bj = BoxJenkinsResult.from_polynomials(
            d["B"], d["F"], d["C"], d["D"], d["delays"], noise_variance=d["noise_variance"]
        )
        self.noise_variance = d["noise_variance"]

    def prewhiten(self, x):
        """``x`` filtered by the inverse noise model ``D/C`` (:meth:`BoxJenkinsResult.prewhiten`)."""
        return self._bj.prewhiten(x)

    def simulate(self, u):
        """The deterministic part's response to the inputs ``u`` [their units] (:meth:`BoxJenkinsResult.simulate`)."""
        return self._bj.simulate(u)


def software_versions(packages=VERSIONED_PACKAGES) -> dict:
    """The installed versions of ``packages``.

    Parameters
    ----------
    packages : sequence of str
        Distribution names (default :data:`VERSIONED_PACKAGES`).

    Returns
    -------
    dict of str to str or None
        None for a package that is not installed.
    """
    import importlib.metadata as md

    out = {}
    for pkg in packages:
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = None
    return out
