/* A robot loop on a logged episode: each line of the log holds what the
 * robot's sensors gave one control period (the detection, or none, and the
 * odometry) and the command the Python package computed for it. The loop
 * steps the library, prints its commands (t v omega mode), and reports on
 * stderr the largest difference from the Python commands.
 *
 *     ./example episode.csv
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "interception.h"

int main(int argc, char **argv) {
    const char *path = argc > 1 ? argv[1] : "episode.csv";
    FILE *log = fopen(path, "r");
    interception_config config;
    interception_t ctrl;
    char header[256];
    double t, depth, bearing, odom_v, odom_omega, v, omega, worst = 0.0;
    int detected, mode, steps = 0, modes_differ = 0;

    if (log == NULL) {
        fprintf(stderr, "example: cannot open %s\n", path);
        return 2;
    }
    interception_config_default(&config);
    if (interception_init(&ctrl, &config) != INTERCEPTION_OK) {
        fprintf(stderr, "example: %s\n", interception_config_check(&config));
        return 2;
    }
    if (fgets(header, sizeof header, log) == NULL) {
        fprintf(stderr, "example: %s is empty\n", path);
        return 2;
    }
    while (fscanf(log, "%lf,%d,%lf,%lf,%lf,%lf,%lf,%lf,%d", &t, &detected, &depth, &bearing, &odom_v, &odom_omega,
                  &v, &omega, &mode) == 9) {
        interception_detection d;
        interception_output out;
        d.depth = depth;
        d.bearing = bearing;
        if (interception_step(&ctrl, detected ? &d : NULL, odom_v, odom_omega, &out) != INTERCEPTION_OK) {
            fprintf(stderr, "example: bad input at t = %g s\n", t);
            return 1;
        }
        printf("%.3f %.17g %.17g %d\n", t, out.v, out.omega, out.mode);
        worst = fmax(worst, fmax(fabs(out.v - v), fabs(out.omega - omega)));
        modes_differ += out.mode != mode;
        steps++;
    }
    fclose(log);
    fprintf(stderr, "%d steps; largest difference from the Python commands %.3g; %d modes differ\n", steps,
            worst, modes_differ);
    return steps > 0 ? 0 : 1;
}
