"""The HDF5 results file's layout: the names its writer and its readers share (no imports).

One file per run, written iteration by iteration by :mod:`.writer` and read
by :mod:`.reader`. Layout (schema version :data:`SCHEMA_VERSION`;
``docs/results.md`` documents it and later tools rely on these names)::

    /                     attributes: schema_version, ailc_version, created_utc,
                          status (running|complete|diverged|interrupted|failed),
                          message, iterations_completed, iterations_planned,
                          dt, record_dt, T, scheme, config_sha256, git_commit, name,
                          n_joints, n_rules, controller_kind, oracle (true when the
                          controller reads the true plant state, e.g. pd with measured
                          velocity), python/numpy/numba/h5py/hdf5 versions,
                          host, platform; when diverged: diverged_iteration, diverged_time;
                          when resumed: resumed_utc, resumed_ailc_version, resumed_git_commit,
                          and forced_resume when --force let other code continue it
    /config               the resolved config as YAML text (string dataset)
    /time                 (N,) s
    /reference/{qd,qd_dot,qd_ddot}          (N, n)
    /schedule/{q0,qdot0,eps}                (J_planned, n)
    /signals/<name>       (J, N, k), resizable along J, one chunk per iteration,
                          gzip; which names exist depends on the controller; a
                          one-column m is stored (J, N); u is the torque applied to
                          the plant, and with a torque limit (schema 2) u_cmd the
                          controller's commanded torque before the limit
    /parameters/<c>_T     (J, ...)         what iteration j hands over, e.g. W_T (J, M, n),
                          theta_T (J, 2, n_theta) (rows multiply Y = [1, m])
    /parameters/<c>0      the initial values, e.g. W0, theta0
    /parameters/<c>_profile  the last finished iteration's profile on the profile grid,
                          e.g. W_profile (N_p, M, n), theta_profile (N_p, 2, n_theta)
                          (attributes ``iteration``, ``dt`` = profile_dt); uncompressed
    /metrics/<name>       (J, n) or (J,), attribute ``description``; wall_time (J,);
                          which names exist depends on the controller (and on the
                          ailc that wrote the file: a metric added later is absent)
    /provenance/{ailc_version,git_commit}   (J,) strings: the code that computed
                          each iteration (absent in files of ailc up to aa824c1)
    /diverged             only when diverged: attributes iteration, time; the
                          diverged trial's signals/<name> up to the last healthy
                          sample, NaN after it
    /step_check           only with --check-step: attributes dt, dt_fine, tolerance,
                          status_fine; /step_check/relative_change/<metric> (scalar,
                          attributes tolerance, flagged); /step_check/metrics_fine/<metric>
"""

#: 2 (issue 19): with ``plant.torque_limit`` set, ``/signals/u`` is the applied torque and ``/signals/u_cmd``
#: the commanded one; without a limit (and in every schema-1 file) the two are the same and only ``u`` exists.
SCHEMA_VERSION = 2
SCHEME = "rk4-fixed-step, v re-evaluated at every stage"
STATUSES = ("running", "complete", "diverged", "interrupted", "failed")

#: Description and unit of each signal the shipped kinds record (a kind's own signals bring theirs).
SIGNAL_INFO: dict[str, tuple[str, str]] = {
    "q": ("joint position q_ij(t)", "rad"),
    "q_dot": ("joint velocity q_ij'(t)", "rad/s"),
    "e": ("output tracking error e = qd - q", "rad"),
    "e_hat": ("observer output eh = C^T Eh", "rad"),
    "e_tilde": ("output observation error et = e - eh", "rad"),
    "ea": ("auxiliary error ea = et + ya", "rad"),
    "phi": ("boundary-layer half width phi = eps exp(-lam t)", "rad"),
    "ephi": ("dead-zone error ephi = ea - phi sat(ea/phi)", "rad"),
    "v": ("control law v = W^T xi + robust + stab, at the sample instant", "N m"),
    "u": ("torque u = (L(s)/F(tau s))[v], average over [t_(k-1), t_k] (sample 0: u(0))", "N m"),
    "u_cmd": (
        "commanded torque u_cmd (the law's, before plant.torque_limit), average over [t_(k-1), t_k] (sample 0: u(0))",
        "N m",
    ),
    "m": ("normalization signal m(t)", "1"),
    "fnn": ("filtered-FNN term W^T xi", "N m"),
    "robust": ("robust learning term sgn(ephi) theta^T Y", "N m"),
    "stab": ("stabilization term ephi Y^T Y", "N m"),
    "ed": (
        "velocity error as the controller knows it: dirty derivative of e_m, or qd' - q' if measured (baselines B1)",
        "rad/s",
    ),
    "uff": ("learned feedforward uff_j(t) the trial applied (baselines B2)", "N m"),
}
SQUEEZED = ("m",)  # signals stored (J, N) when they have one column (schema 1)
