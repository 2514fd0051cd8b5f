//! The teleoperation generalized plant of Yan & Salcudean (1996), Fig. 6, and its presets (to be written).
