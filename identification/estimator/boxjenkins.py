"""Box-Jenkins models: multi-input prediction-error estimation with MATLAB ``bj`` conventions.

The multi-input single-output Box-Jenkins model of [1]_ eq. (2),

    y(k) = sum_j B_j(q)/F_j(q) u_j(k) + C(q)/D(q) e(k),

with ``e`` white (variance sigma^2) and polynomials in the backward shift
``q^-1`` counted as in MATLAB's ``bj`` [3]_:

* ``B_j(q) = b_1 q^-nk_j + b_2 q^-(nk_j+1) + ... + b_nb q^-(nk_j+nb_j-1)``:
  ``nb_j`` is the *number of coefficients* of ``B_j`` and ``nk_j`` the input
  delay in samples (leading zeros of ``B_j``);
* ``F_j(q) = 1 + f_1 q^-1 + ... + f_nf q^-nf``, ``C(q) = 1 + c_1 q^-1 + ...
  + c_nc q^-nc``, ``D(q) = 1 + d_1 q^-1 + ... + d_nd q^-nd``: monic, of
  *orders* ``nf_j``, ``nc``, ``nd``.

:func:`box_jenkins` estimates the model by the prediction-error method
([2]_ chapter 7, section 10.3): nonlinear least squares on the one-step
prediction error

    eps(k) = (D/C) (y(k) - sum_j (B_j/F_j) u_j(k)),

every filter started from zero initial conditions, with the analytic
Jacobian (the PEM gradients are filtered, shifted signals):

* d eps / d b_{j,i} = -(D / (C F_j)) u_j(k - nk_j - i + 1),
* d eps / d f_{j,i} = +(D / (C F_j)) w_j(k - i),  with w_j = (B_j/F_j) u_j,
* d eps / d c_i = -(1/C) eps(k - i),
* d eps / d d_i = +(1/C) v(k - i),  with v = y - sum_j w_j.

Because the filters start from rest these are the exact derivatives of the
computed ``eps`` (not an asymptotic approximation).  By default the
predictor's initial state is estimated too: it enters linearly, as impulse
trains ``p_j`` and ``g`` added at the start, ``w_j = (B_j u_j + p_j)/F_j``
and ``eps = (D v + g)/C``, whose derivatives are shifted impulse responses of
``D/(C F_j)`` and ``1/C``.

:class:`BoxJenkinsResult` holds the polynomials, the covariance and the
residual tests, and simulates (``simulate``), prewhitens (``prewhiten``,
``D/C``), predicts and scores (``vaf``, [1]_ eq. 4) with filters from rest.

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024, section 4.1, eqs. (2) and (4).
.. [2] L. Ljung, *System Identification: Theory for the User*, 2nd ed.,
   Prentice Hall, 1999: sections 4.2 (Box-Jenkins structure), 7.6
   (instrumental variables), 9.2-9.3 (asymptotic covariance, with and
   without a correct noise model), 10.2-10.3 (Gauss-Newton PEM and its
   gradients), 10.4 (multistage methods: high-order ARX, IV), 16.6
   (residual analysis).
.. [3] MathWorks, "bj: Estimate Box-Jenkins polynomial model using time
   domain data", System Identification Toolbox documentation
   (``sys = bj(data, [nb nc nd nf nk])``; ``nb`` is "order of the B
   polynomial + 1", ``nk`` the input delay as leading zeros of B).
.. [4] P. C. Young, "Some observations on instrumental variable methods of
   time-series analysis", Int. J. Control 23(5), 593-612, 1976.
   doi:10.1080/00207177608922186 (simplified refined IV, SRIV).
.. [5] E. J. Hannan and J. Rissanen, "Recursive estimation of mixed
   autoregressive-moving average order", Biometrika 69(1), 81-94, 1982.
   doi:10.1093/biomet/69.1.81
.. [6] G. M. Ljung and G. E. P. Box, "On a measure of lack of fit in time
   series models", Biometrika 65(2), 297-303, 1978. doi:10.1093/biomet/65.2.297
"""

from __future__ import annotations

import dataclasses
import numbers
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.optimize
import scipy.signal
import scipy.stats

from identification.metrics import vaf
from steerfeel import DataError, ParameterError

__all__ = ["BoxJenkinsResult", "WhitenessTest", "box_jenkins", "whiteness_test"]

_DELAY_SEARCHES = ("screen", "full")
_INITIALS = ("estimate", "zero")
_FOCUSES = ("prediction", "simulation")
_INIT_SHRINK = 0.9999
"""Initial estimates are pulled to radius ``_INIT_SHRINK * stability_radius``."""
_SWEEPS = 3
"""Backfitting sweeps of the multi-input initialisation and of the delay scan."""
_SCREEN_SRIV = 2
"""SRIV iterations per screened delay (the ARX start on a noise-free target is already close)."""


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class WhitenessTest:
    """Residual tests of a prediction-error model ([2]_ section 16.6).

    The residual ``eps`` of a correct model is white and uncorrelated with
    past and future inputs.  Correlations are sample correlations of the
    mean-removed signals.

    Attributes
    ----------
    lags : ndarray of int
        Autocorrelation lags ``1 .. max_lag``.
    autocorrelation : ndarray
        Normalised autocorrelation ``r_eps(k) / r_eps(0)`` at ``lags``.
    bound : float
        Half-width of the confidence band, ``z / sqrt(N)`` with ``z`` the
        two-sided normal quantile (2.576 at 99 %).
    ljung_box : float
        Ljung-Box statistic ``Q = N (N + 2) sum_k r(k)^2 / (N - k)`` [6]_.
    dof : int
        Its degrees of freedom, ``max_lag - n_noise_params`` (at least 1).
    p_value : float
        ``P(chi2(dof) > Q)``.
    cross_lags : ndarray of int
        Cross-correlation lags ``-max_lag .. max_lag`` (positive: input
        leads the residual).
    cross_correlation : ndarray, shape (m, 2 max_lag + 1)
        Normalised cross-correlation of ``eps(k + lag)`` with ``u_j(k)``.
    cross_statistic : ndarray, shape (m,)
        ``N r' R_u^+ r`` with ``R_u`` the Toeplitz matrix of the input's
        normalised autocorrelation (the asymptotic covariance of ``sqrt(N)
        r`` when ``eps`` is white and independent of ``u``, [2]_ section 16.6),
        restricted to the eigen-directions of ``R_u`` above 1e-8 of its
        largest eigenvalue; chi-square with ``cross_dof[j]`` degrees of freedom.
    cross_dof : ndarray of int, shape (m,)
        Degrees of freedom of ``cross_statistic``.
    cross_p_value : ndarray, shape (m,)
        ``P(chi2(cross_dof) > cross_statistic)``.
    confidence : float
        Confidence level of the tests (0.99).
    n_samples : int
        Number of residuals.
    """

    lags: np.ndarray
    autocorrelation: np.ndarray
    bound: float
    ljung_box: float
    dof: int
    p_value: float
    cross_lags: np.ndarray
    cross_correlation: np.ndarray
    cross_statistic: np.ndarray
    cross_dof: np.ndarray
    cross_p_value: np.ndarray
    confidence: float
    n_samples: int

    @property
    def autocorrelation_inside(self) -> bool:
        """True if every ``|autocorrelation|`` lies inside ``bound`` (MATLAB ``resid`` plot test)."""
        return bool(np.all(np.abs(self.autocorrelation) < self.bound))

    @property
    def cross_correlation_inside(self) -> tuple:
        """Per input: True if every ``|cross_correlation|`` lies inside ``bound``."""
        return tuple(bool(np.all(np.abs(row) < self.bound)) for row in self.cross_correlation)

    @property
    def white(self) -> bool:
        """True if the Ljung-Box test does not reject whiteness at ``confidence``."""
        return bool(self.p_value > 1.0 - self.confidence)

    @property
    def independent(self) -> bool:
        """True if no input's cross-correlation test rejects independence at ``confidence``."""
        return bool(np.all(self.cross_p_value > 1.0 - self.confidence))

    @property
    def passed(self) -> bool:
        """``white and independent``."""
        return self.white and self.independent


@dataclass(frozen=True)
class BoxJenkinsResult:
    """An estimated (or given) multi-input Box-Jenkins model.

    Build one with :func:`box_jenkins` (estimation) or
    :meth:`from_polynomials` (a known model).  Arrays are read-only.

    Attributes
    ----------
    B : tuple of ndarray
        Per input, the ``nb_j`` coefficients ``b_1 .. b_nb`` of ``B_j``
        (without the ``nk_j`` leading zeros), in [unit of y / unit of u_j].
    F : tuple of ndarray
        Per input, the monic denominator ``[1, f_1, ..., f_nf]``.
    C, D : ndarray
        Monic noise numerator ``[1, c_1, ...]`` and denominator ``[1, d_1, ...]``.
    delays : tuple of int
        Input delays ``nk_j`` [samples].
    noise_variance : float
        Innovation variance sigma^2: ``sum eps^2 / (n_used - n_fitted)`` on the
        fitted data, ``n_used`` the samples in the loss and ``n_fitted`` the
        parameters including the initial state [unit of y squared].
    covariance : ndarray, shape (n_params, n_params)
        Parameter covariance ``sigma^2 (J'J)^-1`` ([2]_ section 9.2; for the
        simulation focus the output-error sandwich, see :func:`box_jenkins`),
        ordered as :attr:`parameter_names` (NaN for a given model; inf on
        the diagonal for parameters the data do not determine).
    se : ndarray, shape (n_params,)
        Standard errors, ``sqrt(diag(covariance))`` (NaN if not positive).
    parameter_names : tuple of str
        ``"b{i}[{j}]"`` (coefficient ``b_i`` of input ``j``, ``i`` from 1 as
        in MATLAB, ``j`` from 0), then ``"f{i}[{j}]"``, ``"c{i}"``, ``"d{i}"``:
        all ``b`` of input 0, of input 1, ..., all ``f`` likewise, then
        ``c``, then ``d``.
    loss : float
        ``mean(eps^2)`` over the samples in the loss (MATLAB's loss function).
    n_samples : int
        Number of samples fitted (0 for a given model).
    whiteness : WhitenessTest or None
        Residual tests on the fitted data (None for a given model).
    fit_info : dict
        Details of the fit: ``focus``; ``nfev``, ``status``, ``message``,
        ``optimality`` of the final least-squares fit (the output-error fit
        for the simulation focus, whose loss is ``output_error_loss``);
        ``vaf`` on the fitted data (filters from rest); ``initial``,
        ``initial_state`` (the estimated initial-state parameters) and
        ``n_skip`` (samples left out at the start); ``delay_search`` and
        ``delay_scan`` (per searched input: ``candidates``, their screening
        ``scores`` and the ``bj_loss`` of every fully fitted delay);
        ``rank_deficient``; ``boundary`` (polynomials with a root at the
        stability radius).
    """

    B: tuple
    F: tuple
    C: np.ndarray
    D: np.ndarray
    delays: tuple
    noise_variance: float
    covariance: np.ndarray
    se: np.ndarray
    parameter_names: tuple
    loss: float
    n_samples: int
    whiteness: WhitenessTest | None = None
    fit_info: dict = field(default_factory=dict, compare=False, hash=False)

    # ---------------------------------------------------------------- construction

    @classmethod
    def from_polynomials(cls, B, F, C=(1.0,), D=(1.0,), delays=None, *, noise_variance=float("nan")):
        """A result holding a known model (no data, no covariance).

        Parameters
        ----------
        B : array_like or sequence of array_like
            Coefficients ``b_1 .. b_nb`` of each input's ``B_j`` (a single
            1-D array for one input), without the delay's leading zeros.
        F : array_like or sequence of array_like
            Monic ``[1, f_1, ...]`` per input (same nesting as ``B``).
        C, D : array_like
            Monic noise polynomials (default 1).
        delays : int or sequence of int, optional
            ``nk_j`` per input [samples] (default 0).
        noise_variance : float
            Innovation variance sigma^2, if known.

        Returns
        -------
        BoxJenkinsResult
            With ``covariance`` and ``se`` NaN, ``n_samples`` 0 and
            ``whiteness`` None.

        Raises
        ------
        ParameterError
            If a polynomial is not monic, is empty or not finite, or the
            numbers of B, F and delays differ.
        """
        B_list = _poly_list(B, "B")
        F_list = _poly_list(F, "F")
        if len(F_list) != len(B_list):
            raise ParameterError(f"B has {len(B_list)} inputs but F has {len(F_list)}")
        m = len(B_list)
        for j, f in enumerate(F_list):
            _check_monic(f, f"F[{j}]")
        C = _check_monic(np.asarray(C, float).ravel(), "C")
        D = _check_monic(np.asarray(D, float).ravel(), "D")
        nk = (0,) * m if delays is None else _int_tuple(delays, m, "delays", minimum=0)
        st = _Structure(tuple(len(b) for b in B_list), tuple(len(f) - 1 for f in F_list), len(C) - 1, len(D) - 1, nk)
        p = st.n_params
        return cls(
            B=tuple(_ro(b) for b in B_list),
            F=tuple(_ro(f) for f in F_list),
            C=_ro(C),
            D=_ro(D),
            delays=nk,
            noise_variance=float(noise_variance),
            covariance=_ro(np.full((p, p), np.nan)),
            se=_ro(np.full(p, np.nan)),
            parameter_names=st.names(),
            loss=float("nan"),
            n_samples=0,
            whiteness=None,
            fit_info={},
        )

    # ---------------------------------------------------------------- structure

    @property
    def n_inputs(self) -> int:
        """Number of inputs ``m``."""
        return len(self.B)

    @property
    def orders(self) -> dict:
        """MATLAB orders: ``nb``, ``nf``, ``nk`` (tuples per input), ``nc``, ``nd`` (ints)."""
        return {
            "nb": tuple(len(b) for b in self.B),
            "nc": len(self.C) - 1,
            "nd": len(self.D) - 1,
            "nf": tuple(len(f) - 1 for f in self.F),
            "nk": tuple(self.delays),
        }

    @property
    def parameters(self) -> np.ndarray:
        """Parameter vector ordered as :attr:`parameter_names`."""
        return _pack(self.B, self.F, self.C, self.D)

    # ---------------------------------------------------------------- signals

    def simulate(self, u) -> np.ndarray:
        """Deterministic output ``sum_j (B_j q^-nk_j / F_j) u_j`` from rest.

        Parameters
        ----------
        u : array_like, shape (N,) or (N, m)
            Inputs [their units].

        Returns
        -------
        ndarray, shape (N,)
            Simulated output [unit of y].
        """
        U = _check_inputs(u, self.n_inputs)
        return _simulate_parts(self.B, self.F, self.delays, U).sum(axis=0)

    def prewhiten(self, x) -> np.ndarray:
        """Apply the inverse noise model ``1/H_n = D/C`` from rest.

        Parameters
        ----------
        x : array_like, shape (N,)
            Signal [any unit].

        Returns
        -------
        ndarray, shape (N,)
            ``(D/C) x`` [same unit].
        """
        x = _check_signal(x, "x")
        return scipy.signal.lfilter(self.D, self.C, x)

    def residuals(self, y, u) -> np.ndarray:
        """One-step prediction errors ``eps = (D/C)(y - simulate(u))`` from rest.

        Parameters
        ----------
        y : array_like, shape (N,)
            Output [unit of y].
        u : array_like, shape (N,) or (N, m)
            Inputs.

        Returns
        -------
        ndarray, shape (N,)
            Residuals [unit of y].
        """
        y = _check_signal(y, "y")
        U = _check_inputs(u, self.n_inputs, n=len(y))
        return self.prewhiten(y - self.simulate(U))

    def predict(self, y, u) -> np.ndarray:
        """One-step-ahead prediction ``yhat(k | k-1) = y(k) - eps(k)``.

        Parameters
        ----------
        y : array_like, shape (N,)
            Measured output [unit of y].
        u : array_like, shape (N,) or (N, m)
            Inputs.

        Returns
        -------
        ndarray, shape (N,)
            Predicted output [unit of y].
        """
        y = _check_signal(y, "y")
        return y - self.residuals(y, u)

    def vaf(self, y, u) -> float:
        """Variance accounted for by the deterministic part in simulation, [1]_ eq. (4).

        ``VAF = (1 - sum (y - ysim)^2 / sum y^2) * 100`` with ``ysim =
        simulate(u)``; not mean-removed, not one-step prediction.

        Parameters
        ----------
        y : array_like, shape (N,)
            Measured output [unit of y].
        u : array_like, shape (N,) or (N, m)
            Inputs.

        Returns
        -------
        float
            VAF [%].

        Raises
        ------
        DataError
            If ``y`` is identically zero (:func:`identification.metrics.vaf`:
            no energy, VAF undefined).
        """
        y = _check_signal(y, "y")
        ysim = self.simulate(_check_inputs(u, self.n_inputs, n=len(y)))
        return vaf(y, ysim)

    def residual_test(self, y, u, *, max_lag=25, confidence=0.99) -> WhitenessTest:
        """Whiteness and input-independence tests of the residuals on (new) data.

        Parameters
        ----------
        y : array_like, shape (N,)
            Output.
        u : array_like, shape (N,) or (N, m)
            Inputs.
        max_lag : int
            Largest lag tested (25, as MATLAB's ``resid``).
        confidence : float
            Confidence level in (0, 1) (0.99).

        Returns
        -------
        WhitenessTest
        """
        y = _check_signal(y, "y")
        U = _check_inputs(u, self.n_inputs, n=len(y))
        return whiteness_test(
            self.residuals(y, U),
            U,
            max_lag=max_lag,
            confidence=confidence,
            n_noise_params=len(self.C) + len(self.D) - 2,
        )

    # ---------------------------------------------------------------- transfer functions

    def noise_model(self, dt=True):
        """Noise model ``H_n = C/D`` as a discrete :class:`control.TransferFunction`.

        ``C(z^-1)/D(z^-1)`` is written in positive powers of ``z`` by
        multiplying numerator and denominator by ``z^max(nc, nd)``.

        Parameters
        ----------
        dt : float or True
            Sample period [s] (True: unspecified discrete time).

        Returns
        -------
        control.TransferFunction
        """
        n = max(len(self.C), len(self.D))
        return _tf(self.C, self.D, n, dt)

    def input_model(self, j, dt=True):
        """Input model ``B_j q^-nk_j / F_j`` as a discrete :class:`control.TransferFunction`.

        Parameters
        ----------
        j : int
            Input index (from 0).
        dt : float or True
            Sample period [s] (True: unspecified discrete time).

        Returns
        -------
        control.TransferFunction

        Raises
        ------
        ParameterError
            If ``j`` is not an input index.
        """
        if isinstance(j, bool) or not isinstance(j, numbers.Integral) or not 0 <= j < self.n_inputs:
            raise ParameterError(f"input index must be an int in [0, {self.n_inputs - 1}], got {j!r}")
        num = np.concatenate([np.zeros(self.delays[j]), self.B[j]])
        return _tf(num, self.F[j], max(len(num), len(self.F[j])), dt)


# --------------------------------------------------------------------------- public function


def box_jenkins(
    y,
    u,
    nb=6,
    nc=5,
    nd=5,
    nf=5,
    delays=None,
    *,
    delay_range=(0, 40),
    delay_search="screen",
    n_candidates=3,
    focus="prediction",
    initial="estimate",
    max_iter=200,
    tol=None,
    stability_radius=0.9999,
    max_lag=25,
    confidence=0.99,
) -> BoxJenkinsResult:
    """Estimate a multi-input Box-Jenkins model by the prediction-error method.

    Parameters
    ----------
    y : array_like, shape (N,)
        Output [any unit].
    u : array_like, shape (N,) or (N, m)
        Inputs [any units].
    nb : int or sequence of int
        Number of coefficients of each ``B_j`` (>= 1), MATLAB's ``nb``;
        a scalar applies to every input.
    nc, nd : int
        Orders of the noise polynomials ``C`` and ``D`` (>= 0).
    nf : int or sequence of int
        Order of each ``F_j`` (>= 0).
    delays : int or sequence of (int or None), optional
        Input delays ``nk_j`` [samples].  None (the default) searches every
        input's delay over ``delay_range``; a sequence may mix fixed delays
        and None (searched).
    delay_range : tuple of int
        ``(lowest, highest)`` delay searched, inclusive [samples].
    delay_search : {"screen", "full"}
        ``"screen"`` (default): every candidate delay is scored by a cheap
        linear fit (see Notes), then the full fit is run at the
        ``n_candidates`` best-scored delays (and the current one) and the
        delay of least loss wins.  ``"full"``: the full fit at every
        candidate.  With several inputs the search is coordinate-wise (one
        input at a time, the others at their current delays), repeated until
        no delay changes (at most 3 sweeps).
    n_candidates : int
        Number of best-screened delays given the full fit (>= 1).
    focus : {"prediction", "simulation"}
        ``"prediction"`` (default, MATLAB's default ``Focus``): minimise the
        one-step prediction error ``eps`` over all of ``B_j, F_j, C, D``.
        ``"simulation"``: minimise the simulation (output) error over
        ``B_j, F_j`` (an output-error fit), then fit ``C, D`` to its residual
        ``v`` by the prediction-error ARMA fit ``eps = (D/C) v``; delays are
        then ranked by the simulation error.  See Notes for when to use it.
    initial : {"estimate", "zero"}
        ``"estimate"`` (default): the predictor's initial state is estimated
        with the parameters (``sum nf_j + max(nc, nd)`` nuisance parameters,
        entering linearly) and the first ``max_j(nk_j + nb_j) - 1`` samples,
        where unknown pre-sample inputs act directly, are left out of the
        loss (with a delay search: the largest candidate's count, the same for
        every candidate).  ``"zero"``: every filter starts from rest and
        every sample counts.  Records cut from the middle of a longer run
        need ``"estimate"``: from rest, the start-up transient of a slow
        noise model can outweigh the rest of the loss by orders of magnitude.
    max_iter : int
        Maximum number of residual evaluations of each nonlinear
        least-squares fit (``max_nfev`` of :func:`scipy.optimize.least_squares`).
    tol : float, optional
        ``ftol``, ``xtol`` and ``gtol`` of the least-squares fits.  Default:
        ``xtol = gtol = 1e-8`` and ``ftol = 0.01 / N``, i.e. a fit stops once
        a step lowers ``N loss / sigma^2`` (twice the Gaussian
        log-likelihood) by less than 0.01, a change of no statistical
        consequence; it saves many iterations along flat valleys (near
        pole-zero cancellations of over-parameterised noise models).
    stability_radius : float
        Every root of ``F_j``, ``C`` and ``D`` is kept at modulus below
        this, in (0, 1] (default 0.9999).
    max_lag : int
        Largest lag of the residual tests (25).
    confidence : float
        Confidence level of the residual tests (0.99).

    Returns
    -------
    BoxJenkinsResult

    Raises
    ------
    DataError
        If ``y`` or ``u`` has the wrong shape, mismatched lengths, NaN or
        inf, an identically zero input, or too few samples for the number
        of parameters and delays.
    ParameterError
        If an order, delay or option is invalid.

    Notes
    -----
    *Initialisation* (each fit at given delays): a long ARX (order
    ``L = min(20, N/50)``, FIR of ``nb_j + L`` taps) estimates the inverse
    noise model ``A_L`` and the input models.  Two starts for the
    ``B_j, F_j`` are built: the ARX + SRIV ([4]_) reduction of the long
    ARX's noise-free response, and SRIV on the data themselves (backfitting
    over the inputs); from each an output-error fit is run (on the data
    prefiltered by ``A_L`` for the prediction focus, i.e. the Box-Jenkins
    loss with the noise model fixed at ``1/A_L``) and the better is kept.
    ``C, D`` come from its residual by Hannan-Rissanen [5]_ refined by a
    prediction-error ARMA fit.  Roots outside the unit circle are reflected
    (``1/conj(root)``) and pulled inside ``0.9999 stability_radius``.

    *Estimation*: :func:`scipy.optimize.least_squares` (trust-region
    reflective, ``x_scale="jac"``) with the analytic Jacobian of the module
    docstring.  A trial step that puts a root of ``F_j``, ``C`` or ``D`` at
    or beyond ``stability_radius`` is rejected (its residual is returned as
    inf, which makes the trust region shrink), so every iterate, and the
    result, is strictly stable.  ``fit_info["boundary"]`` lists the
    polynomials with a root within 1e-4 of ``stability_radius`` (a
    constrained optimum: treat with care).

    *Delay screening*: per input, one long ARX with its FIR spanning
    ``delay_range``; per candidate, the ARX + SRIV reduction of its
    noise-free response to the structure at that delay, scored by the
    output-error loss on the data (prefiltered by ``A_L`` for the prediction
    focus), initial state fitted, over the same samples for all candidates.
    The score is a cheap stand-in for the fit's loss; the final choice is
    always by the full fit's loss among the best-scored candidates.

    *Covariance*: ``sigma^2 (J'J)^-1`` of the model parameters from the SVD
    of the column-normalised Jacobian at the optimum, the initial-state
    columns projected out ([2]_ section 9.2).  For the simulation focus, the
    output-error sandwich ``sigma^2 M^-1 Psi' H H' Psi M^-1`` (``M = Psi'
    Psi``, ``H`` the Toeplitz matrix of ``C/D``; [2]_ section 9.3) for
    ``B_j, F_j``, block-diagonal with the ARMA covariance of ``C, D``.
    Parameters in a direction of relative singular value below 1e-10 get an
    infinite variance (``fit_info["rank_deficient"]``).

    *Which focus*: with the exact structure both are consistent; the
    prediction focus is efficient.  With an under-modelled ``B/F`` and a
    noise model whose innovations are tiny next to its low-frequency power
    (smooth outputs sampled fast, e.g. steerfeel's noise-free-sensor
    handwheel angle at 100 Hz), the prediction loss hardly depends on the
    low-frequency input model, and its simulation VAF is then poorly
    determined; the simulation focus gives the VAF upper bound directly.
    """
    y = _check_signal(y, "y", error=DataError)
    U = _check_data_inputs(u, len(y))
    m = U.shape[1]
    nb_t = _int_tuple(nb, m, "nb", minimum=1)
    nf_t = _int_tuple(nf, m, "nf", minimum=0)
    nc = _int_scalar(nc, "nc", minimum=0)
    nd = _int_scalar(nd, "nd", minimum=0)
    lo, hi = _delay_range(delay_range)
    fixed = _delay_spec(delays, m)
    if focus not in _FOCUSES:
        raise ParameterError(f"focus must be one of {_FOCUSES}, got {focus!r}")
    if initial not in _INITIALS:
        raise ParameterError(f"initial must be one of {_INITIALS}, got {initial!r}")
    if delay_search not in _DELAY_SEARCHES:
        raise ParameterError(f"delay_search must be one of {_DELAY_SEARCHES}, got {delay_search!r}")
    n_candidates = _int_scalar(n_candidates, "n_candidates", minimum=1)
    max_iter = _int_scalar(max_iter, "max_iter", minimum=1)
    if tol is not None and not (isinstance(tol, numbers.Real) and 0 < tol < 1):
        raise ParameterError(f"tol must be None or in (0, 1), got {tol!r}")
    if not (isinstance(stability_radius, numbers.Real) and 0 < stability_radius <= 1):
        raise ParameterError(f"stability_radius must be in (0, 1], got {stability_radius!r}")
    max_lag = _int_scalar(max_lag, "max_lag", minimum=1)
    if not (isinstance(confidence, numbers.Real) and 0 < confidence < 1):
        raise ParameterError(f"confidence must be in (0, 1), got {confidence!r}")

    n = len(y)
    n_par = sum(nb_t) + sum(nf_t) + nc + nd
    max_nk = max(hi if nk is None else nk for nk in fixed)
    max_lag_model = max((hi if fixed[j] is None else fixed[j]) + nb_t[j] for j in range(m))
    n_min = max(max_lag_model, nc, nd) + max(4 * n_par, 20)
    if n < n_min:
        raise DataError(f"too few samples: {n} for {n_par} parameters and delays up to {max_nk}; need at least {n_min}")
    if max_lag >= n // 2:
        raise ParameterError(f"max_lag {max_lag} must be below half the record length ({n // 2})")

    ic = initial == "estimate"
    ftol = 0.01 / n if tol is None else float(tol)
    xtol = 1e-8 if tol is None else float(tol)
    opts = _Options(max_iter=max_iter, tol=xtol, radius=float(stability_radius), ic=ic, focus=focus, ftol=ftol)
    searched = [j for j in range(m) if fixed[j] is None]
    n_skip = max_lag_model - 1 if ic else 0
    st = _Structure(nb_t, nf_t, nc, nd, tuple(lo if d is None else d for d in fixed), ic=ic, n_skip=n_skip)
    scan = {}
    if not searched:
        fit = _fit(y, U, st, opts)
    else:
        fit, scan = _search_delays(y, U, st, searched, range(lo, hi + 1), delay_search, n_candidates, opts)
    return _make_result(fit, y, U, scan, delay_search if searched else None, max_lag, confidence)


def whiteness_test(residuals, u=None, *, max_lag=25, confidence=0.99, n_noise_params=0) -> WhitenessTest:
    """Autocorrelation (Ljung-Box) and input cross-correlation tests of residuals.

    Parameters
    ----------
    residuals : array_like, shape (N,)
        Prediction errors ``eps``.
    u : array_like, shape (N,) or (N, m), optional
        Inputs for the cross-correlation test (none: ``m = 0``).
    max_lag : int
        Largest lag (25, as MATLAB's ``resid``).
    confidence : float
        Confidence level in (0, 1) (0.99: band ``+-2.576/sqrt(N)``).
    n_noise_params : int
        Fitted noise-model parameters (``nc + nd``), subtracted from the
        Ljung-Box degrees of freedom [6]_.

    Returns
    -------
    WhitenessTest

    Raises
    ------
    DataError
        If the residuals are not finite, constant, or shorter than ``2 max_lag + 2``.
    ParameterError
        If ``max_lag`` or ``confidence`` is invalid.
    """
    e = _check_signal(residuals, "residuals", error=DataError)
    n = len(e)
    max_lag = _int_scalar(max_lag, "max_lag", minimum=1)
    if not (isinstance(confidence, numbers.Real) and 0 < confidence < 1):
        raise ParameterError(f"confidence must be in (0, 1), got {confidence!r}")
    if n < 2 * max_lag + 2:
        raise DataError(f"{n} residuals are too few for max_lag {max_lag}")
    U = np.zeros((n, 0)) if u is None else _check_data_inputs(u, n)
    e = e - e.mean()
    ee = float(e @ e)
    if ee == 0.0:
        raise DataError("residuals are constant")
    z = float(scipy.stats.norm.ppf(0.5 + confidence / 2))
    lags = np.arange(1, max_lag + 1)
    full = scipy.signal.correlate(e, e, mode="full", method="fft")[n - 1 :] / ee
    r = full[1 : max_lag + 1]
    q = float(n * (n + 2) * np.sum(r**2 / (n - lags)))
    dof = max(max_lag - int(n_noise_params), 1)
    cross_lags = np.arange(-max_lag, max_lag + 1)
    m = U.shape[1]
    cc = np.zeros((m, cross_lags.size))
    stat = np.zeros(m)
    cdof = np.zeros(m, dtype=int)
    for j in range(m):
        x = U[:, j] - U[:, j].mean()
        xx = float(x @ x)
        if xx == 0.0:
            raise DataError(f"input {j} is constant")
        c = scipy.signal.correlate(e, x, mode="full", method="fft")
        cc[j] = c[n - 1 - max_lag : n + max_lag] / np.sqrt(ee * xx)
        rho = scipy.signal.correlate(x, x, mode="full", method="fft")[n - 1 : n + 2 * max_lag] / xx
        w, V = np.linalg.eigh(scipy.linalg.toeplitz(rho))
        keep = w > 1e-8 * w.max()
        proj = V[:, keep].T @ cc[j]
        stat[j] = n * float(np.sum(proj**2 / w[keep]))
        cdof[j] = int(keep.sum())
    return WhitenessTest(
        lags=_ro(lags),
        autocorrelation=_ro(r),
        bound=z / np.sqrt(n),
        ljung_box=q,
        dof=dof,
        p_value=float(scipy.stats.chi2.sf(q, dof)),
        cross_lags=_ro(cross_lags),
        cross_correlation=_ro(cc),
        cross_statistic=_ro(stat),
        cross_dof=_ro(cdof),
        cross_p_value=_ro(scipy.stats.chi2.sf(stat, cdof)),
        confidence=float(confidence),
        n_samples=n,
    )


# --------------------------------------------------------------------------- structure and packing


@dataclass(frozen=True)
class _Structure:
    """Orders and delays; ``ic``: estimate the predictor's initial state; ``n_skip``: rows left out."""

    nb: tuple
    nf: tuple
    nc: int
    nd: int
    nk: tuple
    ic: bool = False
    n_skip: int = 0

    @property
    def m(self):
        return len(self.nb)

    @property
    def n_params(self):
        return sum(self.nb) + sum(self.nf) + self.nc + self.nd

    @property
    def n_gamma(self):
        return max(self.nc, self.nd) if self.ic else 0

    @property
    def n_ic(self):
        return (sum(self.nf) if self.ic else 0) + self.n_gamma

    @property
    def n_total(self):
        return self.n_params + self.n_ic

    def names(self):
        out = [f"b{i + 1}[{j}]" for j in range(self.m) for i in range(self.nb[j])]
        out += [f"f{i + 1}[{j}]" for j in range(self.m) for i in range(self.nf[j])]
        out += [f"c{i + 1}" for i in range(self.nc)] + [f"d{i + 1}" for i in range(self.nd)]
        return tuple(out)

    def with_delay(self, j, nk):
        d = list(self.nk)
        d[j] = nk
        return dataclasses.replace(self, nk=tuple(d))

    def unpack(self, theta):
        """(B list, F list, C, D) from the first ``n_params`` entries of ``theta``."""
        k = 0
        Bs, Fs = [], []
        for nb in self.nb:
            Bs.append(theta[k : k + nb])
            k += nb
        for nf in self.nf:
            Fs.append(np.concatenate([[1.0], theta[k : k + nf]]))
            k += nf
        C = np.concatenate([[1.0], theta[k : k + self.nc]])
        k += self.nc
        D = np.concatenate([[1.0], theta[k : k + self.nd]])
        return Bs, Fs, C, D

    def unpack_ic(self, theta):
        """(alpha list per input, gamma): the initial-state parameters after the model parameters."""
        k = self.n_params
        alphas = []
        for nf in self.nf:
            n = nf if self.ic else 0
            alphas.append(theta[k : k + n])
            k += n
        return alphas, theta[k : k + self.n_gamma]


def _pack(Bs, Fs, C, D):
    return np.concatenate(
        [
            *(np.asarray(b, float) for b in Bs),
            *(np.asarray(f, float)[1:] for f in Fs),
            np.asarray(C, float)[1:],
            np.asarray(D, float)[1:],
        ]
    )


@dataclass(frozen=True)
class _Options:
    max_iter: int
    tol: float
    radius: float
    ic: bool
    focus: str = "prediction"
    ftol: float = 1e-8


@dataclass
class _Fit:
    st: _Structure
    theta: np.ndarray
    loss: float
    ls: object
    problem: object
    noise: object = None
    """Simulation focus: the ARMA _Fit of the output error."""
    full_st: object = None
    """Simulation focus: the full Box-Jenkins structure (``st`` is its output-error part)."""

    @property
    def structure(self):
        return self.st if self.full_st is None else self.full_st


# --------------------------------------------------------------------------- filtering helpers


def _full_b(b, nk):
    return np.concatenate([np.zeros(nk), b])


def _shift(x, s):
    """``x(k - s)`` with zeros before the start."""
    if s == 0:
        return x
    out = np.zeros_like(x)
    if s < len(x):
        out[s:] = x[: len(x) - s]
    return out


def _lagged(x, lags):
    """Matrix whose columns are ``x(k - lag)`` (zero before the start)."""
    n = len(x)
    out = np.zeros((n, len(lags)))
    for c, lag in enumerate(lags):
        if lag < n:
            out[lag:, c] = x[: n - lag]
    return out


def _simulate_parts(Bs, Fs, nks, U):
    parts = np.zeros((len(Bs), U.shape[0]))
    for j, (b, f, nk) in enumerate(zip(Bs, Fs, nks)):
        parts[j] = scipy.signal.lfilter(_full_b(b, nk), f, U[:, j])
    return parts


def _max_root(p):
    p = np.trim_zeros(np.asarray(p, float), "b")
    if len(p) <= 1:
        return 0.0
    return float(np.max(np.abs(np.roots(p))))


def _stabilise(p, radius):
    """Reflect roots outside the unit circle (1/conj), then pull every root inside ``radius``."""
    p = np.asarray(p, float)
    if not np.all(np.isfinite(p)):
        return np.r_[1.0, np.zeros(len(p) - 1)]
    if len(p) <= 1 or _max_root(p) < radius:
        return p
    roots = np.roots(np.trim_zeros(p, "b"))
    mod = np.abs(roots)
    roots = np.where(mod > 1.0, 1.0 / np.conj(roots), roots)
    mod = np.abs(roots)
    roots = np.where(mod >= radius, roots * (radius / np.maximum(mod, 1e-300)), roots)
    q = np.real(np.poly(roots))
    return np.concatenate([q, np.zeros(len(p) - len(q))])


def _tf(num, den, n, dt):
    import control

    num = np.concatenate([num, np.zeros(n - len(num))])
    den = np.concatenate([den, np.zeros(n - len(den))])
    return control.TransferFunction(num, den, dt)


# --------------------------------------------------------------------------- prediction-error problem


class _Problem:
    """Residual and analytic Jacobian of the Box-Jenkins prediction error (cached per theta).

    With ``st.ic`` the predictor's initial state enters linearly:
    ``w_j = (B_j q^-nk_j u_j + p_j)/F_j`` and ``eps = (D v + g)/C`` with
    ``p_j``, ``g`` impulse trains on the first ``nf_j``, ``max(nc, nd)``
    samples (weights ``alpha_j``, ``gamma``); rows ``k < st.n_skip`` (where
    the unknown pre-sample inputs act directly) are left out.  A fixed FIR
    ``prefilter`` A multiplies the inverse noise model: ``eps = (D A/C) v``
    (the output-error fit with a fixed noise model of the initialisation).
    """

    def __init__(self, y, U, st, radius, prefilter=None):
        self.y = y
        self.U = U
        self.st = st
        self.radius = radius
        self.A = np.array([1.0]) if prefilter is None else np.asarray(prefilter, float)
        self._key = None
        self._state = None

    def _evaluate(self, theta):
        key = theta.tobytes()
        if key == self._key:
            return self._state
        st = self.st
        Bs, Fs, C, D = st.unpack(theta)
        alphas, gamma = st.unpack_ic(theta)
        state = None
        if all(_max_root(f) < self.radius for f in Fs) and _max_root(C) < self.radius and _max_root(D) < self.radius:
            n = len(self.y)
            w = np.zeros((st.m, n))
            for j in range(st.m):
                x = scipy.signal.lfilter(_full_b(Bs[j], st.nk[j]), [1.0], self.U[:, j])
                x[: len(alphas[j])] += alphas[j]
                w[j] = scipy.signal.lfilter([1.0], Fs[j], x)
            v = self.y - w.sum(axis=0)
            x = scipy.signal.lfilter(np.convolve(D, self.A), [1.0], v)
            x[: len(gamma)] += gamma
            eps = scipy.signal.lfilter([1.0], C, x)
            if np.all(np.isfinite(eps)):
                state = (Bs, Fs, C, D, w, v, eps)
        self._key, self._state = key, state
        return state

    def output_error(self, theta):
        """``v = y - sum_j w_j`` on every sample (with the estimated initial state), or None."""
        state = self._evaluate(theta)
        return None if state is None else state[5]

    def fun(self, theta):
        state = self._evaluate(theta)
        if state is None:
            return np.full(len(self.y) - self.st.n_skip, np.inf)
        return state[-1][self.st.n_skip :]

    def jac(self, theta):
        state = self._evaluate(theta)
        st = self.st
        n = len(self.y)
        J = np.zeros((n, st.n_total))
        if state is None:
            return J[st.n_skip :]
        Bs, Fs, C, D, w, v, eps = state
        DA = np.convolve(D, self.A)
        CFs = [np.convolve(C, f) for f in Fs]
        col = 0
        gw = []
        for j in range(st.m):
            g = scipy.signal.lfilter(DA, CFs[j], self.U[:, j])
            for i in range(st.nb[j]):
                J[:, col] = -_shift(g, st.nk[j] + i)
                col += 1
            gw.append(scipy.signal.lfilter(DA, CFs[j], w[j]) if st.nf[j] else None)
        for j in range(st.m):
            for i in range(1, st.nf[j] + 1):
                J[:, col] = _shift(gw[j], i)
                col += 1
        if st.nc:
            g = scipy.signal.lfilter([1.0], C, eps)
            for i in range(1, st.nc + 1):
                J[:, col] = -_shift(g, i)
                col += 1
        if st.nd:
            g = scipy.signal.lfilter(self.A, C, v)
            for i in range(1, st.nd + 1):
                J[:, col] = _shift(g, i)
                col += 1
        if st.ic:
            impulse = np.zeros(n)
            impulse[0] = 1.0
            for j in range(st.m):
                if st.nf[j]:
                    h = scipy.signal.lfilter(DA, CFs[j], impulse)
                    for i in range(st.nf[j]):
                        J[:, col] = -_shift(h, i)
                        col += 1
            if st.n_gamma:
                h = scipy.signal.lfilter([1.0], C, impulse)
                for i in range(st.n_gamma):
                    J[:, col] = _shift(h, i)
                    col += 1
        return J[st.n_skip :]


def _pem(y, U, st, theta0, opts, prefilter=None):
    """Prediction-error fit from stable model parameters ``theta0`` (initial state by linear LS)."""
    problem = _Problem(y, U, st, opts.radius, prefilter)
    theta0 = np.concatenate([np.asarray(theta0, float)[: st.n_params], np.zeros(st.n_ic)])
    if st.n_ic:
        # eps is affine in the initial-state parameters: one linear least-squares step
        eps0 = problem.fun(theta0)
        Psi = problem.jac(theta0)[:, st.n_params :]
        theta0[st.n_params :] = -np.linalg.lstsq(Psi, eps0, rcond=None)[0]
    if st.n_total == 0:
        eps = problem.fun(theta0)
        return _Fit(st, theta0, float(np.mean(eps**2)), None, problem)
    ls = scipy.optimize.least_squares(
        problem.fun,
        theta0,
        jac=problem.jac,
        method="trf",
        x_scale="jac",
        ftol=opts.ftol,
        xtol=opts.tol,
        gtol=opts.tol,
        max_nfev=opts.max_iter,
    )
    theta = ls.x
    eps = problem.fun(theta)
    return _Fit(st, theta, float(np.mean(eps**2)), ls, problem)


# --------------------------------------------------------------------------- initialisation


def _ar_order(nc, nd, n):
    """Order L of the long autoregression standing in for the noise model (0 without one)."""
    if nc + nd == 0:
        return 0
    return int(min(max(20, 3 * (nc + nd)), max(n // 50, 1)))


def _init_ar_order(n):
    """Order L of the long ARX of the initialisation and the delay screening."""
    return int(min(20, max(n // 50, 1)))


def _long_arx(y, U, lo, n_fir, L):
    """Long ARX ``A_L y = sum_j B_Lj u_j + e`` by least squares ([2]_ section 10.4).

    ``B_Lj`` has ``n_fir[j]`` taps from delay ``lo[j]``.  Returns (A_L, list
    of the FIR numerators with their ``lo[j]`` leading zeros).
    """
    m = U.shape[1]
    cols = [-_lagged(y, range(1, L + 1))]
    cols += [_lagged(U[:, j], range(lo[j], lo[j] + n_fir[j])) for j in range(m)]
    X = np.hstack(cols)
    start = max(L, max(lo[j] + n_fir[j] for j in range(m)))
    scale = np.sqrt(np.mean(X[start:] ** 2, axis=0))
    scale[scale == 0] = 1.0
    th = np.linalg.lstsq(X[start:] / scale, y[start:], rcond=None)[0] / scale
    A = np.r_[1.0, th[:L]]
    BL, k = [], L
    for j in range(m):
        BL.append(np.r_[np.zeros(lo[j]), th[k : k + n_fir[j]]])
        k += n_fir[j]
    return A, BL


def _oe_loss(r, u, b, F, nk, skip):
    """Simulation error of ``(B/F) q^-nk u`` against r, the initial state of 1/F fitted by LS.

    Returns (mean squared error over rows >= skip, simulated output).
    """
    x = scipy.signal.lfilter(_full_b(b, nk), F, u)
    e = r - x
    nf = len(F) - 1
    if nf:
        impulse = np.zeros(len(r))
        impulse[0] = 1.0
        h = scipy.signal.lfilter([1.0], F, impulse)
        Psi = np.column_stack([_shift(h, i) for i in range(nf)])
        P = Psi[skip:]
        a = np.linalg.lstsq(P.T @ P, P.T @ e[skip:], rcond=1e-12)[0]  # normal equations: nf columns
        x = x + Psi @ a
        e = r - x
    return float(np.mean(e[skip:] ** 2)), x


def _oe_init(r, u, nb, nf, nk, radius, skip, n_iter=8):
    """ARX then SRIV ([4]_) estimate of ``r = (B/F) q^-nk u + noise``; returns (b, F, loss).

    The iterate of least initial-state-corrected simulation error (rows >= skip) is kept.
    """
    ucols = list(range(nk, nk + nb))
    skip = max(skip, nf, nk + nb - 1)
    Xu = _lagged(u, ucols)
    if nf == 0:
        b = np.linalg.lstsq(Xu[skip:], r[skip:], rcond=None)[0]
        return b, np.array([1.0]), _oe_loss(r, u, b, np.array([1.0]), nk, skip)[0]
    phi = np.hstack([-_lagged(r, range(1, nf + 1)), Xu])
    th = np.linalg.lstsq(phi[skip:], r[skip:], rcond=None)[0]
    F = _stabilise(np.r_[1.0, th[:nf]], radius)
    b = th[nf:]
    loss, x = _oe_loss(r, u, b, F, nk, skip)
    best = (loss, b, F)
    for _ in range(n_iter):
        rf = scipy.signal.lfilter([1.0], F, r)
        uf = scipy.signal.lfilter([1.0], F, u)
        xf = scipy.signal.lfilter([1.0], F, x)
        Xuf = _lagged(uf, ucols)[skip:]
        phi = np.hstack([-_lagged(rf, range(1, nf + 1))[skip:], Xuf])
        zeta = np.hstack([-_lagged(xf, range(1, nf + 1))[skip:], Xuf])
        scale = np.sqrt(np.mean(phi**2, axis=0))
        scale[scale == 0] = 1.0
        try:
            th_new = np.linalg.solve(zeta.T @ (phi / scale), zeta.T @ rf[skip:]) / scale
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(th_new)):
            break
        F = _stabilise(np.r_[1.0, th_new[:nf]], radius)
        b = th_new[nf:]
        loss, x = _oe_loss(r, u, b, F, nk, skip)
        if not np.isfinite(loss):
            break
        if loss < best[0]:
            best = (loss, b, F)
        change = np.linalg.norm(th_new - th) / max(np.linalg.norm(th), 1e-300)
        th = th_new
        if change < 1e-7:
            break
    return best[1], best[2], best[0]


def _long_ar(v, order):
    """Least-squares AR(order) of v: (polynomial [1, a...], innovation variance after the start-up)."""
    X = -_lagged(v, range(1, order + 1))
    a = np.linalg.lstsq(X[order:], v[order:], rcond=None)[0]
    res = v[order:] - X[order:] @ a
    return np.r_[1.0, a], float(np.mean(res**2))


def _arma_fit(v, nc, nd, radius, opts, skip=0):
    """Hannan-Rissanen ([5]_) ARMA of ``v[skip:]`` (orders nc, nd) refined by a prediction-error fit (a _Fit)."""
    n = len(v)
    st = _Structure((), (), nc, nd, (), ic=opts.ic)
    if nc == 0 and nd == 0:
        return _pem(v[skip:], np.zeros((n - skip, 0)), st, np.zeros(0), opts)
    L = max(_ar_order(nc, nd, n), nc + nd)
    start = skip + L
    if nc == 0:
        d = np.linalg.lstsq(-_lagged(v, range(1, nd + 1))[start:], v[start:], rcond=None)[0]
        C, D = np.array([1.0]), _stabilise(np.r_[1.0, d], radius)
    else:
        a, _ = _long_ar(v[skip:], L)
        e = np.zeros(n)
        e[skip:] = scipy.signal.lfilter(a, [1.0], v[skip:])
        X = np.hstack([-_lagged(v, range(1, nd + 1)), _lagged(e, range(1, nc + 1))])
        th = np.linalg.lstsq(X[start + L :], v[start + L :], rcond=None)[0]
        D = _stabilise(np.r_[1.0, th[:nd]], radius)
        C = _stabilise(np.r_[1.0, th[nd:]], radius)
    return _pem(v[skip:], np.zeros((n - skip, 0)), st, _pack([], [], C, D), opts)


def _initial_theta(y, U, st, opts, given=None):
    """Stable starting parameters (model part) for the fit of structure ``st``.

    1. a long ARX ``A_L y = sum_j B_Lj u_j + e`` ([2]_ section 10.4): ``1/A_L``
       estimates the noise model and ``B_Lj/A_L`` the input models;
    2. two candidate starts for the ``B_j, F_j`` (inputs in ``given``, index
       -> (b, F), are taken as they are): (a) ARX then SRIV ([4]_) reduction
       of the noise-free long-ARX response of each input, weighted like the
       criterion; (b) SRIV on the data themselves (backfitting over the
       inputs).  The data are prefiltered by ``A_L`` for the prediction
       focus with a noise model (the criterion is then the Box-Jenkins loss
       with the noise model fixed at ``1/A_L``), raw otherwise;
    3. an output-error fit of all ``B_j, F_j`` from each start, on the same
       (prefiltered) data; the one of least loss is kept;
    4. prediction focus: ``C, D`` by Hannan-Rissanen ([5]_) and an ARMA
       prediction-error fit of its output error.

    Returns (theta, output-error _Fit).
    """
    given = {} if given is None else given
    radius = _INIT_SHRINK * opts.radius
    m, n = st.m, len(y)
    L = _init_ar_order(n)
    A, BL = _long_arx(y, U, st.nk, [nb + L for nb in st.nb], L)
    weighted = opts.focus == "prediction" and st.nc + st.nd > 0
    skip = max(st.n_skip, L) if weighted else st.n_skip
    P = A if weighted else np.array([1.0])
    yP = scipy.signal.lfilter(P, [1.0], y)
    UP = scipy.signal.lfilter(P, [1.0], U, axis=0)
    A_stable = _stabilise(A, radius)
    fixed = {j: (np.asarray(b, float), _stabilise(np.asarray(F, float), radius)) for j, (b, F) in given.items()}
    # (a) reduction of the long ARX's noise-free response
    start_a = dict(fixed)
    for j in range(m):
        if j not in fixed:
            if weighted:
                target = scipy.signal.lfilter(BL[j], [1.0], U[:, j])
                inp = scipy.signal.lfilter(A, [1.0], U[:, j])
            else:
                target = scipy.signal.lfilter(BL[j], A_stable, U[:, j])
                inp = U[:, j]
            b, F, _ = _oe_init(target, inp, st.nb[j], st.nf[j], st.nk[j], radius, max(skip, L))
            start_a[j] = (b, F)
    # (b) SRIV on the (prefiltered) data, backfitting over the inputs
    start_b = dict(fixed)
    w = np.zeros((m, n))
    for j, (b, F) in fixed.items():
        w[j] = scipy.signal.lfilter(_full_b(b, st.nk[j]), F, UP[:, j])
    for _sweep in range(1 if m == 1 else _SWEEPS):
        for j in range(m):
            if j in fixed:
                continue
            r = yP - w.sum(axis=0) + w[j]
            b, F, _ = _oe_init(r, UP[:, j], st.nb[j], st.nf[j], st.nk[j], radius, skip)
            start_b[j] = (b, F)
            w[j] = scipy.signal.lfilter(_full_b(b, st.nk[j]), F, UP[:, j])
    st_oe = dataclasses.replace(st, nc=0, nd=0, n_skip=skip)
    fits = []
    for start in (start_a, start_b) if len(fixed) < m else (start_a,):
        theta = _pack([start[j][0] for j in range(m)], [start[j][1] for j in range(m)], [1.0], [1.0])
        fits.append(_pem(y, U, st_oe, theta, opts, prefilter=P if weighted else None))
    # least loss, preferring fits without an F root at the stability boundary (a spurious
    # pole-zero pair whose free response fits slow noise through the estimated initial state)
    interior = [f for f in fits if all(_max_root(F) < opts.radius - 1e-4 for F in st_oe.unpack(f.theta)[1])]
    oe = min(interior or fits, key=lambda f: f.loss)
    Bs, Fs, _, _ = st_oe.unpack(oe.theta)
    if opts.focus != "prediction":
        return _pack(Bs, Fs, [1.0], [1.0]), oe
    v = oe.problem.output_error(oe.theta)
    noise = _arma_fit(v, st.nc, st.nd, radius, opts, skip=skip)
    _, _, C, D = noise.st.unpack(noise.theta)
    return _pack(Bs, Fs, _stabilise(C, radius), _stabilise(D, radius)), oe


def _fit(y, U, st, opts, given=None):
    """Fit of structure ``st`` with the chosen focus; the returned _Fit's ``loss`` ranks delays.

    ``focus="prediction"``: the Box-Jenkins prediction-error fit (loss: mean eps^2).
    ``focus="simulation"``: output-error fit of the B_j, F_j (loss: mean squared
    simulation error), then C, D by an ARMA fit of its output error (``noise``).
    """
    theta, oe = _initial_theta(y, U, st, opts, given)
    if opts.focus == "prediction":
        return _pem(y, U, st, theta, opts)
    v = oe.problem.output_error(oe.theta)
    oe.noise = _arma_fit(v, st.nc, st.nd, _INIT_SHRINK * opts.radius, opts, skip=st.n_skip)
    oe.full_st = st
    return oe


# --------------------------------------------------------------------------- delay search


def _screen(r, u, nb, nf, nc, nd, candidates, radius, skip, focus):
    """Screening score of each candidate delay of one input (target r = y minus the other inputs).

    One long ARX with its FIR spanning every candidate; per candidate, the
    ARX + SRIV reduction of its noise-free response (as in the
    initialisation), scored by the output-error loss on the data, initial
    state fitted, rows >= skip (common to all candidates): the data are
    prefiltered by the long-ARX ``A_L`` for the prediction focus with a
    noise model (the Box-Jenkins loss with the noise model fixed at
    ``1/A_L``), raw otherwise.  Returns (scores, {nk: (b, F)}).
    """
    n = len(r)
    L = _init_ar_order(n)
    lo, hi = min(candidates), max(candidates)
    A, BL = _long_arx(r, u[:, None], [lo], [hi - lo + nb + L], L)
    if focus == "prediction" and nc + nd:
        xf = scipy.signal.lfilter(BL[0], [1.0], u)
        uf = scipy.signal.lfilter(A, [1.0], u)
        rs, us = scipy.signal.lfilter(A, [1.0], r), uf
    else:
        xf = scipy.signal.lfilter(BL[0], _stabilise(A, radius), u)
        uf = u
        rs, us = r, u
    skip = max(skip, L)
    scores = np.full(len(candidates), np.inf)
    starts = {}
    for c, nk in enumerate(candidates):
        b, F, _ = _oe_init(xf, uf, nb, nf, nk, radius, skip, n_iter=_SCREEN_SRIV)
        loss = _oe_loss(rs, us, b, F, nk, skip)[0]
        if np.isfinite(loss):
            scores[c] = loss
            starts[nk] = (b, F)
    return scores, starts, A


def _search_delays(y, U, st0, searched, candidates, how, n_candidates, opts):
    """Coordinate-wise delay search from structure ``st0`` (searched delays arbitrary); returns (fit, scan)."""
    candidates = list(candidates)
    radius = _INIT_SHRINK * opts.radius
    m = st0.m
    nb, nf, nc, nd = st0.nb, st0.nf, st0.nc, st0.nd
    skip = st0.n_skip
    st = st0
    first = {}
    # starting delays of the searched inputs: screened one input at a time, the others unmodelled
    for j in searched:
        first[j] = _screen(y, U[:, j], nb[j], nf[j], nc, nd, candidates, radius, skip, opts.focus)
        st = st.with_delay(j, candidates[int(np.argmin(first[j][0]))])
    best = _fit(y, U, st, opts)
    scan = {}
    for _sweep in range(_SWEEPS if m > 1 else 1):
        changed = False
        for j in searched:
            Bs, Fs, _, _ = best.st.unpack(best.theta)
            if m == 1:
                scores, starts, _ = first[j]
            else:
                parts = _simulate_parts(Bs, Fs, best.structure.nk, U)
                r = y - parts.sum(axis=0) + parts[j]
                scores, starts, _ = _screen(r, U[:, j], nb[j], nf[j], nc, nd, candidates, radius, skip, opts.focus)
            if how == "full":
                chosen = [c for c in candidates if c in starts]
            else:
                order = [candidates[i] for i in np.argsort(scores, kind="stable") if np.isfinite(scores[i])]
                chosen = order[:n_candidates]
            current = best.structure.nk[j]
            losses = {current: best.loss}
            given_base = {i: (Bs[i], Fs[i]) for i in range(m) if i != j}
            for c in chosen:
                if c in losses:
                    continue
                fit = _fit(y, U, best.structure.with_delay(j, c), opts, given=given_base)
                losses[c] = fit.loss
                if fit.loss < best.loss:
                    best = fit
            changed = changed or best.structure.nk[j] != current
            scan[j] = {
                "candidates": tuple(candidates),
                "scores": tuple(float(x) for x in scores),
                "bj_loss": dict(sorted(losses.items())),
            }
        if not changed:
            break
    return best, scan


# --------------------------------------------------------------------------- result assembly


def _model_columns(J, p):
    """Model-parameter columns of J with the nuisance (initial-state) columns projected out.

    The model block of ``(J'J)^-1`` equals ``(Jt'Jt)^-1`` for these columns
    ``Jt`` (Frisch-Waugh), and it is computed without the conditioning of the
    nuisance columns.
    """
    Jm, Jn = J[:, :p], J[:, p:]
    if Jn.shape[1] == 0 or p == 0:
        return Jm
    coef = np.linalg.lstsq(Jn, Jm, rcond=None)[0]
    return Jm - Jn @ coef


def _inverse_gram(J):
    """``(J'J)^-1`` by SVD of the column-normalised J; infinite variance in null directions.

    Returns (matrix, rank_deficient).  Parameters with a component above 1e-6
    in a direction of relative singular value below 1e-10 get ``inf`` on the
    diagonal and NaN elsewhere in their row and column.
    """
    p = J.shape[1]
    if p == 0:
        return np.zeros((0, 0)), False
    scale = np.sqrt(np.sum(J**2, axis=0))
    scale[scale == 0] = 1.0
    _, s, Vt = np.linalg.svd(J / scale, full_matrices=False)
    keep = s > 1e-10 * s[0] if s[0] > 0 else np.zeros_like(s, bool)
    Vk = Vt[keep].T
    inv = (Vk / s[keep] ** 2) @ Vk.T
    inv = (inv + inv.T) / 2 / np.outer(scale, scale)
    if np.all(keep):
        return inv, False
    bad = np.any(np.abs(Vt[~keep]) > 1e-6, axis=0)
    inv[bad, :] = np.nan
    inv[:, bad] = np.nan
    inv[bad, bad] = np.inf
    return inv, True


def _make_result(fit, y, U, scan, how, max_lag, confidence):
    st = fit.structure
    if fit.noise is None:
        # prediction focus: sigma^2 (J'J)^-1 of the joint fit, the initial state projected out
        eps = fit.problem.fun(fit.theta)
        sigma2 = float(eps @ eps) / max(len(eps) - st.n_total, 1)
        inv, rank_deficient = _inverse_gram(_model_columns(fit.problem.jac(fit.theta), st.n_params))
        cov = sigma2 * inv
        Bs, Fs, C, D = st.unpack(fit.theta)
        loss, ls, initial_state = fit.loss, fit.ls, fit.theta[st.n_params :]
    else:
        # simulation focus: output-error B, F with the sandwich covariance under v = (C/D) e
        # ([2]_ section 9.3), block-diagonal with the ARMA covariance of C, D
        noise = fit.noise
        eps = noise.problem.fun(noise.theta)
        sigma2 = float(eps @ eps) / max(len(eps) - noise.st.n_total, 1)
        _, _, C, D = noise.st.unpack(noise.theta)
        Bs, Fs, _, _ = fit.st.unpack(fit.theta)
        p_g = fit.st.n_params
        psi = _model_columns(fit.problem.jac(fit.theta), p_g)
        z = scipy.signal.lfilter(C, D, psi[::-1], axis=0)[::-1]
        minv, rank_deficient = _inverse_gram(psi)
        with np.errstate(invalid="ignore"):
            cov_g = sigma2 * (minv @ (z.T @ z) @ minv) if p_g else np.zeros((0, 0))
        if rank_deficient:
            bad = ~np.isfinite(np.diag(minv))
            cov_g[bad, :] = np.nan
            cov_g[:, bad] = np.nan
            cov_g[bad, bad] = np.inf
        inv_h, rd_h = _inverse_gram(_model_columns(noise.problem.jac(noise.theta), noise.st.n_params))
        cov = scipy.linalg.block_diag(cov_g, sigma2 * inv_h)
        rank_deficient = rank_deficient or rd_h
        loss, ls = noise.loss, fit.ls
        initial_state = np.concatenate([fit.theta[p_g:], noise.theta[noise.st.n_params :]])
    diag = np.diag(cov).copy()
    diag[~(diag > 0)] = np.nan
    se = np.sqrt(diag)
    near = fit.problem.radius - 1e-4
    boundary = [f"F[{j}]" for j, f in enumerate(Fs) if _max_root(f) > near]
    boundary += [name for name, poly in (("C", C), ("D", D)) if _max_root(poly) > near]
    ysim = _simulate_parts(Bs, Fs, st.nk, U).sum(axis=0)
    info = {
        "focus": "prediction" if fit.noise is None else "simulation",
        "nfev": None if ls is None else int(ls.nfev),
        "status": None if ls is None else int(ls.status),
        "message": None if ls is None else str(ls.message),
        "optimality": None if ls is None else float(ls.optimality),
        "output_error_loss": float(fit.loss) if fit.noise is not None else None,
        "vaf": vaf(y, ysim) if float(y @ y) > 0 else float("nan"),  # undefined (zero y) is recorded as NaN
        "initial": "estimate" if st.ic else "zero",
        "initial_state": tuple(float(x) for x in initial_state),
        "n_skip": st.n_skip,
        "delay_search": how,
        "delay_scan": scan,
        "rank_deficient": rank_deficient,
        "boundary": tuple(boundary),
    }
    wt = whiteness_test(
        eps, U[len(y) - len(eps) :], max_lag=max_lag, confidence=confidence, n_noise_params=st.nc + st.nd
    )
    return BoxJenkinsResult(
        B=tuple(_ro(np.array(b)) for b in Bs),
        F=tuple(_ro(f) for f in Fs),
        C=_ro(C),
        D=_ro(D),
        delays=tuple(int(k) for k in st.nk),
        noise_variance=sigma2,
        covariance=_ro(cov),
        se=_ro(se),
        parameter_names=st.names(),
        loss=float(loss),
        n_samples=len(y),
        whiteness=wt,
        fit_info=info,
    )


# --------------------------------------------------------------------------- validation helpers


def _ro(a):
    a = np.array(a)
    a.setflags(write=False)
    return a


def _check_signal(x, name, *, error=DataError):
    try:
        x = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{name} must be a numeric array") from None
    if x.ndim == 2 and x.shape[1] == 1:
        x = x[:, 0]
    if x.ndim != 1:
        raise error(f"{name} must be 1-D, got shape {x.shape}")
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        raise error(f"{name} contains NaN or inf (first at sample {bad[0]})")
    return x


def _as_matrix(u, name="u"):
    try:
        U = np.asarray(u, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"{name} must be a numeric array") from None
    if U.ndim == 1:
        U = U[:, None]
    if U.ndim != 2:
        raise DataError(f"{name} must have shape (N,) or (N, m), got {U.shape}")
    return U


def _check_data_inputs(u, n):
    U = _as_matrix(u)
    if U.shape[0] != n:
        raise DataError(f"u has {U.shape[0]} samples but y has {n}")
    if U.shape[1] == 0:
        raise DataError("u has no input columns")
    bad = np.argwhere(~np.isfinite(U))
    if bad.size:
        raise DataError(f"u contains NaN or inf (first at sample {bad[0][0]}, input {bad[0][1]})")
    for j in range(U.shape[1]):
        if not np.any(U[:, j]):
            raise DataError(f"input {j} is identically zero")
    return U


def _check_inputs(u, m, n=None):
    U = _as_matrix(u)
    if U.shape[1] != m:
        raise DataError(f"u has {U.shape[1]} input columns but the model has {m}")
    if n is not None and U.shape[0] != n:
        raise DataError(f"u has {U.shape[0]} samples but y has {n}")
    if not np.all(np.isfinite(U)):
        raise DataError("u contains NaN or inf")
    return U


def _is_int(v):
    return isinstance(v, numbers.Integral) and not isinstance(v, (bool, np.bool_))


def _int_scalar(v, name, *, minimum):
    if not _is_int(v):
        raise ParameterError(f"{name} must be an int, got {v!r}")
    if v < minimum:
        raise ParameterError(f"{name} must be >= {minimum}, got {v}")
    return int(v)


def _int_tuple(v, m, name, *, minimum):
    if np.ndim(v) == 0:
        vals = (v,) * m
    else:
        vals = tuple(v)
        if len(vals) != m:
            raise ParameterError(f"{name} has {len(vals)} entries but there are {m} inputs")
    return tuple(_int_scalar(x, name, minimum=minimum) for x in vals)


def _delay_spec(delays, m):
    if delays is None:
        return [None] * m
    vals = (delays,) * m if np.ndim(delays) == 0 else tuple(delays)
    if len(vals) != m:
        raise ParameterError(f"delays has {len(vals)} entries but there are {m} inputs")
    return [None if d is None else _int_scalar(d, "delays", minimum=0) for d in vals]


def _delay_range(dr):
    try:
        lo, hi = dr
    except (TypeError, ValueError):
        raise ParameterError(f"delay_range must be a pair (lowest, highest), got {dr!r}") from None
    lo = _int_scalar(lo, "delay_range[0]", minimum=0)
    hi = _int_scalar(hi, "delay_range[1]", minimum=0)
    if hi < lo:
        raise ParameterError(f"delay_range must have lowest <= highest, got {dr!r}")
    return lo, hi


def _poly_list(P, name):
    """A list of 1-D arrays from one array (one input) or a sequence of them."""
    if isinstance(P, np.ndarray):
        P = [P] if P.ndim <= 1 else list(P)
    elif isinstance(P, numbers.Real):
        P = [[P]]
    else:
        P = list(P)
        if all(isinstance(x, numbers.Real) for x in P):
            P = [P]
    out = []
    for j, p in enumerate(P):
        try:
            a = np.asarray(p, float).ravel()
        except (TypeError, ValueError):
            raise ParameterError(f"{name}[{j}] must be numeric") from None
        if a.size == 0 or not np.all(np.isfinite(a)):
            raise ParameterError(f"{name}[{j}] must be a non-empty finite array")
        out.append(a)
    if not out:
        raise ParameterError(f"{name} has no inputs")
    return out


def _check_monic(p, name):
    if p.size == 0 or not np.all(np.isfinite(p)):
        raise ParameterError(f"{name} must be a non-empty finite array")
    if p[0] != 1.0:
        raise ParameterError(f"{name} must be monic (leading coefficient 1), got {p[0]!r}")
    return p
