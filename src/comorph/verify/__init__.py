"""Verification: whether a design and its motion hold in physics, checked by code other than the
optimiser's. It owns the dense check (the motion curve sampled densely, its dynamics recomputed by
Pinocchio's RNEA on the exported URDF (replay/dense_dynamics), every limit checked between frames), the MuJoCo replay's
verdict on the same curve, and verification.json.

May import model/, plan/, problem/, record/, export/ and replay/; never view/, run.py or cli/."""

from comorph.replay.dense_dynamics import DenseDynamics, dense_dynamics
from comorph.verify.limits import LimitCheck
from comorph.verify.verification import VERIFICATION_FILE, PointVerification, VerifyOptions, load_verification, verify_point, verify_run

__all__ = ["VERIFICATION_FILE", "DenseDynamics", "LimitCheck", "PointVerification", "VerifyOptions", "dense_dynamics", "load_verification", "verify_point", "verify_run"]
