"""amcl configurations the tests share."""

from __future__ import annotations

#: amcl's defaults before it took ROS's, spelled in today's parameters: z from a 99 % confidence,
#: recovery on at 0.001 / 0.1 on Thrun's mean likelihood, the Model's sensor and motion models,
#: an update at every scan. The pinned references were written with these.
AMCL_AS_WRITTEN = {
    "min_particles": 100,
    "max_particles": 5000,
    "kld_err": 0.01,
    "kld_confidence": 0.99,
    "update_min_d": -1.0,
    "update_min_a": -1.0,
    "recovery_alpha_slow": 0.001,
    "recovery_alpha_fast": 0.1,
    "recovery_mean": "evidence",
    "odom_model_type": "model",
    "laser_model_type": "model",
}
