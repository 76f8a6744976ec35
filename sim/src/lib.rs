//! cheetah-sim: floating-base multibody Mini Cheetah with compliant contact and the motor-board law.
