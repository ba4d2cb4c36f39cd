/*
 * config.h: constants of the manipulator FMU (one model core, any robot).
 */
#ifndef MANIP_FMU_CONFIG_H
#define MANIP_FMU_CONFIG_H

/* The robot description the FMU reads at instantiation (written by `manip build`). */
#define FMU_ROBOT_FILE "robot.txt"
#define FMU_ROBOT_MAGIC "manip-robot 1"

/* Relative tolerance when the importer gives none (fmi2SetupExperiment / fmi3EnterInitializationMode). */
#define FMU_DEFAULT_TOLERANCE 1e-6
/* Absolute tolerance = relative tolerance * this (per state component). */
#define FMU_ATOL_SCALE 1e-2
/* Stick-slip events allowed within one communication step before the step is refused. */
#define FMU_MAX_EVENTS_PER_STEP 10000
/* CVODE internal steps allowed within one communication step. */
#define FMU_MAX_INTERNAL_STEPS 100000

#define FMU_FRICTION_NONE 0
#define FMU_FRICTION_SMOOTH 1
#define FMU_FRICTION_STICK_SLIP 2
#define FMU_INTEGRATOR_BDF 0
#define FMU_INTEGRATOR_ADAMS 1

#endif
