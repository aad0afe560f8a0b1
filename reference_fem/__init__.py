"""FEM references on scikit-fem: linear elasticity and St Venant-Kirchhoff."""
