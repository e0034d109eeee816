/* The API of interception.h around the generated step. */
#include <math.h>
#include <string.h>

#include "interception.h"
#include "interception_casadi_step.h"

int interception_init(interception_t *self, const interception_config *config) {
    if (interception_config_check(config) != NULL) return INTERCEPTION_BAD_CONFIG;
    self->config = *config;
    interception_config_pack(config, self->parameters);
    interception_reset(self);
    return INTERCEPTION_OK;
}

void interception_reset(interception_t *self) {
    interception_memory_initial(self->memory);
}

int interception_step(interception_t *self, const interception_detection *detection, double odom_v,
                      double odom_omega, interception_output *out) {
    /* Without a detection the filter only predicts; z is then unused but finite. */
    double z[2] = {1.0, 0.0};
    double detected = 0.0;
    double odometry[2];
    double command[2], mode, tracked;
    if (detection != NULL) {
        if (!isfinite(detection->depth) || !(detection->depth > 0.0) || !isfinite(detection->bearing))
            return INTERCEPTION_BAD_DETECTION;
        z[0] = detection->depth;
        z[1] = detection->bearing;
        detected = 1.0;
    }
    if (!isfinite(odom_v) || !isfinite(odom_omega)) return INTERCEPTION_BAD_ODOMETRY;
    odometry[0] = odom_v;
    odometry[1] = odom_omega;

    /* Inputs and outputs in the order of interception.export.c.INPUTS and OUTPUTS. */
    self->arg[0] = self->memory;
    self->arg[1] = z;
    self->arg[2] = &detected;
    self->arg[3] = odometry;
    self->arg[4] = self->parameters;
    self->res[0] = self->memory_next;
    self->res[1] = command;
    self->res[2] = &mode;
    self->res[3] = out->estimate;
    self->res[4] = &tracked;
    if (interception_casadi_step(self->arg, self->res, self->iw, self->w, 0) != 0) return INTERCEPTION_FAILED;
    memcpy(self->memory, self->memory_next, sizeof self->memory);
    out->v = command[0];
    out->omega = command[1];
    out->mode = (int)mode;
    out->tracked = tracked != 0.0;
    return INTERCEPTION_OK;
}
