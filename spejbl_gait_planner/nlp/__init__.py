"""The nonlinear program: grid evaluation, derivatives, the term contract, costs, constraints."""
