/*
 * teleop_device_link.h — the teleop device link, version 1, for a device process in C.
 *
 * Header-only (C99, POSIX sockets). A device process — next to its vendor SDK — streams
 * readings to a teleop site over UDP and applies the actuator commands the site sends back.
 * The layout is docs/device-link.md (and protocol/src/device_link.rs): little-endian, one
 * fixed-size message per datagram. Packing is byte by byte, so the code does not depend on the
 * compiler's struct layout or the host's byte order.
 *
 *   tdl_link link;
 *   if (tdl_open(&link, "127.0.0.1", 9100) != 0) { ... }      // the site's --device udp:ADDR
 *   for (;;) {                                                // at the device's rate (>= site)
 *       tdl_reading r = {0};  r.axes = 1;  r.enable = 1;
 *       r.position_m[0] = ...;                                // from the SDK
 *       tdl_send_reading(&link, &r, now_ns());                // seq and applied_command_seq filled in
 *       tdl_poll_commands(&link, now_ns());                   // newest valid command, non-blocking
 *       double f[TDL_AXES];  tdl_force_to_apply(&link, now_ns(), f);  // zeros after the timeout
 *       ...                                                   // send f to the SDK
 *   }
 *
 * Safety: tdl_force_to_apply returns zero force when no valid command arrived for
 * TDL_COMMAND_TIMEOUT_NS (20 ms, the link's specification) or the site asked to hold zero —
 * the device side of the watchdog. The site has its own (--device-timeout-ms).
 */
#ifndef TELEOP_DEVICE_LINK_H
#define TELEOP_DEVICE_LINK_H

#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <netinet/in.h>
#include <stdint.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

#define TDL_AXES 6
#define TDL_READING_LEN 176
#define TDL_COMMAND_LEN 80
#define TDL_FLAG_ENABLE 0x01u
#define TDL_FLAG_FAULT 0x02u
#define TDL_MODE_HOLD_ZERO 0u
#define TDL_MODE_APPLY 1u
/* A device holds zero force when no valid command came for this long (the link's spec). */
#define TDL_COMMAND_TIMEOUT_NS 20000000ull

typedef struct {
    uint32_t seq;            /* from 1 at device start; tdl_send_reading fills it */
    uint64_t device_time_ns; /* the device's own clock */
    uint8_t axes;            /* 1..6 */
    int enable;              /* deadman/clutch pressed, or robot ready */
    int fault;               /* the device reports a fault */
    double position_m[TDL_AXES];
    double velocity_m_per_s[TDL_AXES];
    double force_n[TDL_AXES]; /* f_h at the master, f_e at the slave; 0 if not sensed */
    uint64_t applied_command_seq; /* tdl_send_reading fills it */
} tdl_reading;

typedef struct {
    uint32_t seq;
    uint64_t site_time_ns;
    uint8_t axes;
    uint8_t mode; /* TDL_MODE_HOLD_ZERO or TDL_MODE_APPLY */
    double force_n[TDL_AXES];
    uint64_t reading_seq;
} tdl_command;

static inline void tdl_put_u32(uint8_t *b, uint32_t v) {
    for (int i = 0; i < 4; i++) b[i] = (uint8_t)(v >> (8 * i));
}
static inline void tdl_put_u64(uint8_t *b, uint64_t v) {
    for (int i = 0; i < 8; i++) b[i] = (uint8_t)(v >> (8 * i));
}
static inline uint32_t tdl_get_u32(const uint8_t *b) {
    uint32_t v = 0;
    for (int i = 0; i < 4; i++) v |= (uint32_t)b[i] << (8 * i);
    return v;
}
static inline uint64_t tdl_get_u64(const uint8_t *b) {
    uint64_t v = 0;
    for (int i = 0; i < 8; i++) v |= (uint64_t)b[i] << (8 * i);
    return v;
}
static inline void tdl_put_f64(uint8_t *b, double x) {
    uint64_t v;
    memcpy(&v, &x, 8);
    tdl_put_u64(b, v);
}
static inline double tdl_get_f64(const uint8_t *b) {
    uint64_t v = tdl_get_u64(b);
    double x;
    memcpy(&x, &v, 8);
    return x;
}

/* Packs a reading (as given) into its 176 bytes. */
static inline void tdl_pack_reading(const tdl_reading *r, uint8_t out[TDL_READING_LEN]) {
    memset(out, 0, TDL_READING_LEN);
    memcpy(out, "TDR1", 4);
    tdl_put_u32(out + 4, r->seq);
    tdl_put_u64(out + 8, r->device_time_ns);
    out[16] = r->axes;
    out[17] = (uint8_t)((r->enable ? TDL_FLAG_ENABLE : 0u) | (r->fault ? TDL_FLAG_FAULT : 0u));
    for (int i = 0; i < TDL_AXES; i++) {
        int used = i < r->axes;
        tdl_put_f64(out + 24 + 8 * i, used ? r->position_m[i] : 0.0);
        tdl_put_f64(out + 72 + 8 * i, used ? r->velocity_m_per_s[i] : 0.0);
        tdl_put_f64(out + 120 + 8 * i, used ? r->force_n[i] : 0.0);
    }
    tdl_put_u64(out + 168, r->applied_command_seq);
}

/* Unpacks and validates a command: 0 when valid, else -1 (wrong size, magic, version, axes,
 * mode, reserved bytes, seq 0, a non-finite force or a non-zero one on an unused axis). */
static inline int tdl_unpack_command(const uint8_t *b, size_t len, tdl_command *c) {
    if (len != TDL_COMMAND_LEN || memcmp(b, "TDC1", 4) != 0) return -1;
    for (int i = 18; i < 24; i++)
        if (b[i] != 0) return -1;
    c->seq = tdl_get_u32(b + 4);
    c->site_time_ns = tdl_get_u64(b + 8);
    c->axes = b[16];
    c->mode = b[17];
    if (c->seq == 0 || c->axes < 1 || c->axes > TDL_AXES || c->mode > TDL_MODE_APPLY) return -1;
    for (int i = 0; i < TDL_AXES; i++) {
        c->force_n[i] = tdl_get_f64(b + 24 + 8 * i);
        if (!isfinite(c->force_n[i]) || (i >= c->axes && c->force_n[i] != 0.0)) return -1;
    }
    c->reading_seq = tdl_get_u64(b + 72);
    return 0;
}

/* The device's end of the link: a non-blocking UDP socket aimed at the site. */
typedef struct {
    int fd;
    struct sockaddr_in site;
    uint32_t next_seq;          /* of the next reading */
    uint32_t last_command_seq;  /* newest valid command applied (0: none yet) */
    uint64_t last_command_ns;   /* when it arrived, device clock */
    tdl_command command;        /* the newest valid command */
    uint64_t rejected;          /* datagrams that were not valid commands */
} tdl_link;

/* Opens a non-blocking UDP socket bound to an ephemeral port, aimed at the site's
 * address. 0 on success, -1 with errno set. */
static inline int tdl_open(tdl_link *l, const char *site_ip, uint16_t site_port) {
    memset(l, 0, sizeof *l);
    l->next_seq = 1;
    l->site.sin_family = AF_INET;
    l->site.sin_port = htons(site_port);
    if (inet_pton(AF_INET, site_ip, &l->site.sin_addr) != 1) {
        errno = EINVAL;
        return -1;
    }
    l->fd = socket(AF_INET, SOCK_DGRAM, 0);
    if (l->fd < 0) return -1;
    int flags = fcntl(l->fd, F_GETFL, 0);
    if (flags < 0 || fcntl(l->fd, F_SETFL, flags | O_NONBLOCK) < 0) {
        close(l->fd);
        return -1;
    }
    return 0;
}

/* Sends one reading: fills in its seq and the seq of the newest command applied. 0 on
 * success (or a full socket buffer: the next reading supersedes it), -1 on error. */
static inline int tdl_send_reading(tdl_link *l, tdl_reading *r, uint64_t now_ns) {
    uint8_t b[TDL_READING_LEN];
    r->seq = l->next_seq++;
    r->device_time_ns = now_ns;
    r->applied_command_seq = l->last_command_seq;
    tdl_pack_reading(r, b);
    ssize_t n = sendto(l->fd, b, sizeof b, 0, (const struct sockaddr *)&l->site, sizeof l->site);
    if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != ECONNREFUSED) return -1;
    return 0;
}

/* Reads every pending datagram without blocking; keeps the newest valid command from the
 * site's address whose seq is above the last one's. Returns how many valid commands came. */
static inline int tdl_poll_commands(tdl_link *l, uint64_t now_ns) {
    int got = 0;
    for (;;) {
        uint8_t b[TDL_COMMAND_LEN + 1];
        struct sockaddr_in from;
        socklen_t from_len = sizeof from;
        ssize_t n = recvfrom(l->fd, b, sizeof b, 0, (struct sockaddr *)&from, &from_len);
        if (n < 0) break; /* EAGAIN: nothing more */
        tdl_command c;
        int from_site = from.sin_addr.s_addr == l->site.sin_addr.s_addr && from.sin_port == l->site.sin_port;
        if (!from_site || tdl_unpack_command(b, (size_t)n, &c) != 0 || c.seq <= l->last_command_seq) {
            l->rejected++;
            continue;
        }
        l->command = c;
        l->last_command_seq = c.seq;
        l->last_command_ns = now_ns;
        got++;
    }
    return got;
}

/* The force to apply now, per axis: the newest command's when it asks to apply and is younger
 * than TDL_COMMAND_TIMEOUT_NS, else zero on every axis. Returns 1 when applying, 0 when
 * holding zero. */
static inline int tdl_force_to_apply(const tdl_link *l, uint64_t now_ns, double force_n[TDL_AXES]) {
    int fresh = l->last_command_seq != 0 && now_ns - l->last_command_ns <= TDL_COMMAND_TIMEOUT_NS;
    int apply = fresh && l->command.mode == TDL_MODE_APPLY;
    for (int i = 0; i < TDL_AXES; i++) force_n[i] = (apply && i < l->command.axes) ? l->command.force_n[i] : 0.0;
    return apply;
}

#endif /* TELEOP_DEVICE_LINK_H */
