"""Physics replay: the optimised motion played back open loop in MuJoCo on the exported MJCF, with the
reference and feed-forward it follows and the figures that say whether the design holds up, and
the motion's inverse dynamics by Pinocchio on the exported URDF (dense_dynamics), which are that
feed-forward and the dense check's forces.

May import model/, plan/, problem/ and export/; never view/ or cli/."""
