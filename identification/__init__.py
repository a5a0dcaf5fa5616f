"""identification: fitting steerfeel driver models to measured trials.

Uses ``steerfeel`` only through its public API.  The Box-Jenkins estimator,
the prewhitened prediction error, the GA + SQP optimiser and the four-step
procedure of Niu & Cole (2024) are built in the identification issue; this
package holds nothing yet.
"""
