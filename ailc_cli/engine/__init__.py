"""The compiled closed loop: state layout (loop), right-hand side and RK4 (closed_loop)."""
