"""A 2D finite-element continuum reference of the cells and films (issue 9, SPEC.md section 5).

Total-Lagrangian finite elements of hard-magnetic neo-Hookean solids (Zhao et al. 2019):
the free energy per reference volume is ``W(F) = W_nH(F) - (F M) . B`` with ``M`` the
referential remanent magnetization (A/m) and ``B`` the applied uniform field (T). Cells and
films are meshed with quadratic (9-node) quadrilaterals of scikit-fem (the optional extra
``.[fe]``); the energy, its gradient and its Hessian are assembled here (vectorized numpy),
with gravity, a frictionless penalty substrate and penalty contact between the facing end
faces of neighbouring cells, and solved by load-stepped Newton with a line search.

Modules: :mod:`.material` (energy densities), :mod:`.mesh` (the chain mesh of a Structure),
:mod:`.assembly` (energy, residual and tangent), :mod:`.contact` (substrate and cell-cell
penalties), :mod:`.solver` (Newton, line search, load stepping), :mod:`.model` (a scene at a
field, the ``magbots reference`` result), :mod:`.axial` (a straight bar compressed along
its axis against E A / L). Never imported by the envs or the core.
"""
