"""RK4 in the rod's M-orthonormal modal coordinates, both scenes: ``solve.rk4_modal_solve``."""
