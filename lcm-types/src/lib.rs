//! Mini Cheetah LCM wire types, generated from `lcm/*.lcm`, plus the liblcm transport and log files.
