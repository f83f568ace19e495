"""The gait parametrisation: the 43 parameters, cubic splines, the half step, initial guesses."""
