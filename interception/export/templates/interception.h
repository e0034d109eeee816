/* interception: the prediction-based interception controller and its person
 * filter, for a robot's control loop. C99, no heap, libm only.
 *
 * Each control period: give the latest detection of the person (or NULL) and
 * the robot's odometry (its v, omega over the last period); get the command.
 *
 *     interception_config config;
 *     interception_t ctrl;
 *     interception_config_default(&config);
 *     config.d_stop = 1.2;
 *     if (interception_init(&ctrl, &config) != 0) {
 *         fprintf(stderr, "%s\n", interception_config_check(&config));
 *     }
 *     for (;;) {  // every config.T seconds
 *         interception_detection d = {depth, bearing};      // from the detector
 *         interception_output out;
 *         interception_step(&ctrl, seen ? &d : NULL, odom_v, odom_omega, &out);
 *         send(out.v, out.omega);                            // m/s, rad/s
 *     }
 *
 * Frames: REP 103, the base frame with x forward and y to the left; the
 * detection's bearing is measured from x towards y. SI units, radians.
 * The configuration struct and the sizes come from interception_config.h,
 * generated with the step from the Python package's casadi Functions.
 */
#ifndef INTERCEPTION_H
#define INTERCEPTION_H

#include "interception_config.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Results of interception_init and interception_step. */
#define INTERCEPTION_OK 0
#define INTERCEPTION_BAD_CONFIG (-1)     /* interception_config_check names the field */
#define INTERCEPTION_BAD_DETECTION (-2)  /* depth not finite and > 0, or bearing not finite */
#define INTERCEPTION_BAD_ODOMETRY (-3)   /* v or omega not finite */
#define INTERCEPTION_FAILED (-4)         /* the generated step failed (not expected) */

/* One detection of the person by the robot's detector. */
typedef struct interception_detection {
    double depth;    /* distance from the robot, m, > 0 */
    double bearing;  /* direction in the base frame, rad (0 ahead, positive to the left) */
} interception_detection;

/* What one step computed. */
typedef struct interception_output {
    double v;            /* linear velocity to command, m/s */
    double omega;        /* angular velocity to command, rad/s */
    int mode;            /* INTERCEPTION_APPROACH, INTERCEPTION_SETTLE or INTERCEPTION_STOP */
    int tracked;         /* 1 while the filter holds a track of the person */
    double estimate[4];  /* the person in the base frame: x, y (m), vx, vy (m/s) */
} interception_output;

/* The controller and its filter; everything the step needs lives here. */
typedef struct interception_t {
    interception_config config;
    double parameters[INTERCEPTION_N_PARAMETERS];
    double memory[INTERCEPTION_N_MEMORY];
    double memory_next[INTERCEPTION_N_MEMORY];
    const double *arg[INTERCEPTION_SZ_ARG];
    double *res[INTERCEPTION_SZ_RES];
    long long int iw[INTERCEPTION_SZ_IW + 1];
    double w[INTERCEPTION_SZ_W + 1];
} interception_t;

/* Check and take the configuration and start an interception (INTERCEPTION_OK or _BAD_CONFIG). */
int interception_init(interception_t *self, const interception_config *config);
/* Start a new interception: forget the track, release the latched stop. */
void interception_reset(interception_t *self);
/* One control period. detection: the latest detection since the last call, or NULL.
 * odom_v, odom_omega: the robot's velocity over the last period (the odometry's twist).
 * Until the first detection the command is (0, 0), mode INTERCEPTION_STOP (not latched).
 * On an error nothing changes and out is not written. */
int interception_step(interception_t *self, const interception_detection *detection, double odom_v,
                      double odom_omega, interception_output *out);

#ifdef __cplusplus
}
#endif

#endif
