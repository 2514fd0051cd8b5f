/*
 * example_device.c — a device process on the teleop device link (teleop_device_link.h).
 *
 * It simulates, per axis, a mass–spring–damper (the device with its local loop) with an
 * optional wall and a constant push (a scripted hand), streams readings to a site at a fixed
 * rate and applies the site's actuator forces; after 20 ms without a valid command it holds
 * zero force. Replace the two places marked SDK with your device's calls and drop the
 * simulation. Build and run:
 *
 *   cc -std=c99 -O2 -Wall -Wextra -Werror -o example_device example_device.c -lm
 *   ./example_device --site 127.0.0.1:9100 --axes 1 --rate-hz 1000
 *
 * Options (SI units): --site IP:PORT (required), --axes N (1..6, default 1), --rate-hz R
 * (default 1000), --duration-s S (default: until SIGINT/SIGTERM), --mass-kg M (0.2),
 * --damping B (8.4 N·s/m), --stiffness K (180 N/m), --push-n F (0 N on every axis),
 * --wall-m X, --wall-stiffness KW and --wall-damping BW (a wall at x = X, none by default:
 * beyond it the environment pushes back with -(KW·depth + BW·v), never pulling), --report
 * hand|wall (which force the reading carries: the push, as a master's hand-force sensor would,
 * or the environment's force on the device, as a slave's force sensor, negative in the wall;
 * default wall), --enable-after-ms T (the enable bit is set T ms after start, default 0). At
 * exit it prints one line of counts.
 */
#define _POSIX_C_SOURCE 200809L
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "teleop_device_link.h"

static volatile sig_atomic_t stop_requested = 0;
static void on_signal(int sig) { (void)sig; stop_requested = 1; }

static uint64_t now_ns(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (uint64_t)t.tv_sec * 1000000000ull + (uint64_t)t.tv_nsec;
}

typedef struct {
    char ip[64];
    unsigned port;
    int axes;
    double rate_hz, duration_s, mass, damping, stiffness, push, wall_m, wall_k, wall_b, enable_after_ms;
    int report_hand;
} options;

static int usage(const char *why) {
    fprintf(stderr, "example_device: %s\nusage: example_device --site IP:PORT [--axes N] [--rate-hz R] "
                    "[--duration-s S] [--mass-kg M] [--damping B] [--stiffness K] [--push-n F] "
                    "[--wall-m X --wall-stiffness KW --wall-damping BW] [--report hand|wall] "
                    "[--enable-after-ms T]\n", why);
    return 2;
}

/* A number for option `name`: finite, else a usage error. */
static int number(const char *name, const char *text, double *out) {
    char *end = NULL;
    double v = strtod(text, &end);
    if (end == text || *end != '\0' || !isfinite(v)) {
        fprintf(stderr, "example_device: %s needs a finite number, got \"%s\"\n", name, text);
        return -1;
    }
    *out = v;
    return 0;
}

static int parse(int argc, char **argv, options *o) {
    *o = (options){.axes = 1, .rate_hz = 1000, .duration_s = -1, .mass = 0.2, .damping = 8.4,
                   .stiffness = 180, .wall_m = INFINITY, .wall_k = 0, .port = 0};
    double axes = 1;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!v) return usage("an option lacks its value");
        int bad = 0;
        if (!strcmp(a, "--site")) {
            const char *colon = strrchr(v, ':');
            if (!colon || colon - v >= (long)sizeof o->ip) return usage("--site is IP:PORT");
            memcpy(o->ip, v, (size_t)(colon - v));
            o->ip[colon - v] = '\0';
            double port;
            bad = number("--site port", colon + 1, &port) || port < 1 || port > 65535;
            o->port = (unsigned)port;
        } else if (!strcmp(a, "--axes")) bad = number(a, v, &axes) || axes < 1 || axes > TDL_AXES;
        else if (!strcmp(a, "--rate-hz")) bad = number(a, v, &o->rate_hz) || o->rate_hz < 1 || o->rate_hz > 20000;
        else if (!strcmp(a, "--duration-s")) bad = number(a, v, &o->duration_s) || o->duration_s <= 0;
        else if (!strcmp(a, "--mass-kg")) bad = number(a, v, &o->mass) || o->mass <= 0;
        else if (!strcmp(a, "--damping")) bad = number(a, v, &o->damping) || o->damping < 0;
        else if (!strcmp(a, "--stiffness")) bad = number(a, v, &o->stiffness) || o->stiffness < 0;
        else if (!strcmp(a, "--push-n")) bad = number(a, v, &o->push);
        else if (!strcmp(a, "--wall-m")) bad = number(a, v, &o->wall_m);
        else if (!strcmp(a, "--wall-stiffness")) bad = number(a, v, &o->wall_k) || o->wall_k < 0;
        else if (!strcmp(a, "--wall-damping")) bad = number(a, v, &o->wall_b) || o->wall_b < 0;
        else if (!strcmp(a, "--enable-after-ms")) bad = number(a, v, &o->enable_after_ms) || o->enable_after_ms < 0;
        else if (!strcmp(a, "--report")) {
            bad = strcmp(v, "hand") && strcmp(v, "wall");
            o->report_hand = !strcmp(v, "hand");
        } else return usage("unknown option");
        if (bad) {
            fprintf(stderr, "example_device: bad value \"%s\" for %s\n", v, a);
            return 2;
        }
        i++;
    }
    o->axes = (int)axes;
    return o->port ? 0 : usage("--site is required");
}

int main(int argc, char **argv) {
    options o;
    int rc = parse(argc, argv, &o);
    if (rc) return rc;
    tdl_link link;
    if (tdl_open(&link, o.ip, (uint16_t)o.port) != 0) {
        perror("example_device: opening the link");
        return 1;
    }
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    double x[TDL_AXES] = {0}, v[TDL_AXES] = {0}, f_cmd[TDL_AXES] = {0}, max_abs_x = 0;
    const double dt = 1.0 / o.rate_hz;
    const uint64_t period_ns = (uint64_t)(1e9 / o.rate_hz), start = now_ns();
    uint64_t readings = 0, applied_ticks = 0;
    struct timespec next;
    clock_gettime(CLOCK_MONOTONIC, &next);
    while (!stop_requested) {
        uint64_t t = now_ns();
        if (o.duration_s > 0 && (double)(t - start) * 1e-9 >= o.duration_s) break;
        tdl_poll_commands(&link, t);
        applied_ticks += (uint64_t)tdl_force_to_apply(&link, t, f_cmd);
        /* SDK: apply f_cmd here — dhdSetForce(fx, fy, fz) (Force Dimension), hdSetDoublev(
         * HD_CURRENT_FORCE, f) (OpenHaptics, inside a scheduler callback), falcon.setForce()
         * (libnifalcon), or a robot's torque interface. The simulation stands in: */
        tdl_reading r = {0};
        r.axes = (uint8_t)o.axes;
        r.enable = (double)(t - start) * 1e-6 >= o.enable_after_ms;
        for (int i = 0; i < o.axes; i++) {
            /* The environment's force on the device: pushes back in the wall, never pulls. */
            double env = x[i] > o.wall_m ? fmin(0.0, -(o.wall_k * (x[i] - o.wall_m) + o.wall_b * v[i])) : 0.0;
            double a = (f_cmd[i] + o.push + env - o.damping * v[i] - o.stiffness * x[i]) / o.mass;
            v[i] += a * dt; /* semi-implicit Euler */
            x[i] += v[i] * dt;
            if (fabs(x[i]) > max_abs_x) max_abs_x = fabs(x[i]);
            /* SDK: read the device here — dhdGetPosition(&px, &py, &pz), hdGetDoublev(
             * HD_CURRENT_POSITION, p), falcon.getPosition(): positions in m, velocities in m/s. */
            r.position_m[i] = x[i];
            r.velocity_m_per_s[i] = v[i];
            r.force_n[i] = o.report_hand ? o.push : env;
        }
        if (tdl_send_reading(&link, &r, now_ns()) != 0) {
            perror("example_device: sending a reading");
            return 1;
        }
        readings++;
        next.tv_nsec += (long)period_ns;
        while (next.tv_nsec >= 1000000000L) {
            next.tv_nsec -= 1000000000L;
            next.tv_sec++;
        }
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
    }
    printf("example_device: readings=%llu commands=%u applied_ticks=%llu rejected=%llu max_abs_x_m=%.6g\n",
           (unsigned long long)readings, link.last_command_seq, (unsigned long long)applied_ticks,
           (unsigned long long)link.rejected, max_abs_x);
    close(link.fd);
    return 0;
}
