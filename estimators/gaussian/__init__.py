"""The Gaussian family on filterpy: the template class, measurement forms, safety layer and truncation; ``ekf``, ``ukf``, ``ckf``, ``enkf``."""
