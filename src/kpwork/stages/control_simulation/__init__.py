"""Notebook 07's stage module: the loops' studies (:mod:`.loops`: setup from params, the
three experiments, their tables and plots), the seed's figures and the metrics
(:mod:`.tables`), and seed 000's Tables I and II, prior beside proposed
(:mod:`.comparison`)."""

from .comparison import (  # noqa: F401
    METHODS,
    QUANTITIES,
    TABLE_I,
    TABLE_II,
    compare_servo,
    comparison_metrics,
    servo_perceptions,
    table_i,
    table_ii,
)
from .excavator import (  # noqa: F401
    estimate_calibration,
    fit_error_model,
    pid_rate_sweep,
    pid_study,
    plot_pid,
)
from .loops import (  # noqa: F401
    _FOR,
    MOTOR_RATE_SOURCES,
    PWM_FULL,
    Setup,
    VSJob,
    check_motor_rate,
    dock_study,
    dock_summary,
    ee_offset_m,
    motor_rate_from_velocity,
    plot_dock,
    plot_vs,
    setup,
    valid_pairs,
    vs_studies,
    vs_study,
    vs_summary,
)
from .tables import (  # noqa: F401
    READINGS,
    TABLE_5_1_GT_DEG,
    TABLE_5_1_MEAS_DEG,
    TABLE_5_2,
    dock_metrics,
    perception_metrics,
    pid_metrics,
    pid_readings,
    pid_summary,
    reading_verdict,
    vs_metrics,
)
