/* rtr-simavr: the pack firmware's image on a simulated ATmega2560 (Debian's libsimavr).
 *
 *   rtr-simavr IMAGE.elf --state=DIR --pitch=STEPS --home=P --trigger=STEPS --pulleys=N
 *              [--paired=0|1] [--dead-switch=P,P...|any] [--dead-after=K]
 *              [--stall=rail|winding|bending:AFTER_PULSES] [--stall-op=MOTOR:K]
 *              [--silent-op=K] [--corrupt=RATE] [--drop=RATE] [--seed=S]
 *              [--cut-after-start=OP:US] [--cut-nth-op=N] [--oplog=FILE] [--no-pace]
 *              [--quit-after-us=US]
 *
 * UART0 is bridged to a pseudo-terminal (its path written to DIR/pty), at 115200 baud's
 * byte time. Step pulses (PA0..PA5, direction PC0..PC5) move the mechanism: the bending
 * motors, the carriage (pulley p at (p-1)*pitch steps) and the winding motor. The home
 * switch (PK0, low = closed) is closed while the carriage is at or below the home pulley;
 * the winding switch (PK1) closes once the winding motor has wound `trigger` steps forward
 * at a pulley (a reverse step or a carriage move starts that count again). The bending
 * motors' absolute encoders answer the byte select on PORTF with the byte on PINL. The
 * joints' true lock states (world.json "locks") change when a switch closes: pulley p's
 * joint becomes locked or free (--paired: the layout of rtrkit.pack.program.pulley_index),
 * as in the Python pack's world; a winding that does not reach its switch changes nothing.
 *
 * Faults armed by operations, as the Python pack's (rtrkit.pack.faults): K counts the DONE
 * events the firmware sent (bench operations included); the first operation the firmware
 * acknowledges (ACK .. dur_us=) once K are done is struck half-way through its announced
 * time. --stall-op=MOTOR:K: that motor's pulses move nothing from then until the
 * operation ends (its DONE or FAULT, or a power cut), once (bending: all four);
 * --silent-op=K: the line goes dead both ways from then on, for good (the operation runs
 * on). --dead-after=K: the --dead-switch pulleys (or "any": the first pulley wound) are
 * dead only once K operations are done. --stall=M:N: from power-up, after N pulses, for
 * good (a motor that never recovers).
 *
 * Kept in DIR across restarts (a restart is a power cycle): eeprom.bin (the AVR's EEPROM,
 * written when it changes) and world.json (the mechanism: carriage, bending motors, the
 * wound count), written before eeprom.bin so that they always agree with the firmware's
 * record. DIR/oplog.jsonl is the firmware's own operation record, read from its EEPROM
 * record as it changes (start: an operation id saved as running; done: op_done reaches
 * it; fault), one JSON line per change, so a test can check that no operation completed
 * twice or was skipped. SIGUSR1 cuts the power now (reset, EEPROM and mechanism kept);
 * SIGTERM ends the harness and writes DIR/timing.json.
 *
 * Pacing: the simulated CPU never runs ahead of the wall clock (it sleeps when ahead), so
 * the host's timeouts hold as on hardware; when the machine is too slow to keep up the
 * harness falls behind and timing.json says by how much (lag_max_ms). --no-pace runs
 * free (benchmarks). Timing (cycle counts, deterministic): the longest frame-to-reply
 * (a line's LF delivered to the last byte of its reply), the step interrupt's longest run
 * (PB7 marker) and its share of the CPU, the longest interrupts-off section. */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <pty.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <simavr/avr_eeprom.h>
#include <simavr/avr_ioport.h>
#include <simavr/avr_uart.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>

#define F_CPU 16000000ULL
#define BYTE_CYCLES (F_CPU * 10 / 115200) /* one byte at 115200 8N1 */
#define NV_SLOT0 16
#define NV_SIZE 42 /* firmware/core/pack.c's nv_t */

static avr_t *avr;
static char state_dir[1024];
static int pitch = 960, home_pulley = 1, trigger = 255, pulleys = 12;
static unsigned dead_mask; /* bit p-1: pulley p's switch never closes */
static int dead_any; /* the first pulley wound gets a dead switch */
static long cut_nth = -1, ops_started; /* cut half-way through the nth operation started */
static char oplog_path[1024];
static int stall_motor = -1;
static long stall_after = 0, stall_count = 0;
static int paired = 1;
static char true_locks[16]; /* the joints' true lock states, L/F/? */
static long dead_after = 0; /* dead switches armed once this many DONE seen */
static long dones_seen = 0;  /* DONE events the firmware sent */
static int stall_op_motor = -1; /* 4 rail, 5 winding, 0 bending (all four); -1 none */
static long stall_op_after = 0;
static int stall_op_state; /* 0 armed, 1 waiting for half-way, 2 stalling, 3 used */
static uint64_t stall_op_at;
static long silent_after = -1;
static int silent_state; /* 0 armed, 1 waiting for half-way, 2 silent, 3 never */
static uint64_t silent_at;
static double corrupt_rate = 0, drop_rate = 0;
static uint64_t rng = 88172645463325252ULL;
static int pace = 1;
static long cut_op = -1, cut_delay_us = 0;
static uint64_t cut_at_cycle = 0;
static uint64_t quit_after_cycles = 0;
static volatile sig_atomic_t want_cut, want_quit;

/* the mechanism */
static long long bend[4], carriage, wound, wind_pos;
static int stalled(int m) {
    if (stall_op_state == 2 && (m == stall_op_motor || (stall_op_motor == 0 && m < 4))) return 1;
    return m == stall_motor && stall_count++ >= stall_after;
}
static int dead_armed(void) { return dones_seen >= dead_after; }
static int dir_bits;
static long long pulses[6];
static int world_dirty = 1;

/* the line */
static int master_fd = -1, slave_fd = -1;
static unsigned char inq[8192];
static int inq_head, inq_tail;
static uint64_t next_in_cycle;
static char outline[512];
static int outline_n;

/* timing */
static uint64_t lf_cycle, reply_max, reply_pending, first_pending, first_max;
static uint64_t isr_start, isr_max, isr_total, isr_count;
static uint64_t irqoff_start, irqoff_max, irqoff_max_pc, irqoff_start_pc, irqoff_end_pc;
static double lag_max_s;
static int booted;

/* the firmware's record, as last read */
static unsigned char nv_last[2][NV_SIZE];
static FILE *oplog;

static double urand(void) {
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return (double)(rng >> 11) / 9007199254740992.0;
}

static void path_in(char *out, size_t n, const char *name) {
    snprintf(out, n, "%s/%s", state_dir, name);
}

static void write_atomic(const char *name, const void *data, size_t n) {
    char p[1100], tmp[1200];
    path_in(p, sizeof p, name);
    snprintf(tmp, sizeof tmp, "%s.tmp", p);
    FILE *f = fopen(tmp, "wb");
    if (!f) return;
    fwrite(data, 1, n, f);
    fclose(f);
    rename(tmp, p);
}

static void save_world(void) {
    char buf[512];
    int n = snprintf(buf, sizeof buf,
                     "{\"bend\": [%lld, %lld, %lld, %lld], \"carriage\": %lld, \"wound\": %lld, "
                     "\"wind_pos\": %lld, \"pulses\": [%lld, %lld, %lld, %lld, %lld, %lld], "
                     "\"locks\": \"%s\"}\n",
                     bend[0], bend[1], bend[2], bend[3], carriage, wound, wind_pos, pulses[0],
                     pulses[1], pulses[2], pulses[3], pulses[4], pulses[5], true_locks);
    write_atomic("world.json", buf, (size_t)n);
    world_dirty = 0;
}

static void load_world(void) {
    char p[1100], buf[512];
    path_in(p, sizeof p, "world.json");
    FILE *f = fopen(p, "r");
    memset(true_locks, 'L', (size_t)(pulleys / 2));
    true_locks[pulleys / 2] = 0;
    if (!f) {
        carriage = (long long)(home_pulley - 1) * pitch;
        return;
    }
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[n] = 0;
    if (sscanf(buf,
               "{\"bend\": [%lld, %lld, %lld, %lld], \"carriage\": %lld, \"wound\": %lld, "
               "\"wind_pos\": %lld, \"pulses\": [%lld, %lld, %lld, %lld, %lld, %lld], "
               "\"locks\": \"%15[LF?]\"}",
               &bend[0], &bend[1], &bend[2], &bend[3], &carriage, &wound, &wind_pos, &pulses[0],
               &pulses[1], &pulses[2], &pulses[3], &pulses[4], &pulses[5], true_locks) < 13) {
        fprintf(stderr, "rtr-simavr: %s unreadable; starting a fresh mechanism\n", p);
        memset(bend, 0, sizeof bend);
        carriage = (long long)(home_pulley - 1) * pitch;
        memset(true_locks, 'L', (size_t)(pulleys / 2));
        true_locks[pulleys / 2] = 0;
    }
}

/* ---- pins ---- */
static void set_switches(void) {
    int home_closed = carriage <= (long long)(home_pulley - 1) * pitch;
    int at = (carriage % pitch == 0) ? (int)(carriage / pitch) + 1 : 0;
    int dead = at >= 1 && dead_armed() && (dead_mask >> (at - 1) & 1u);
    int wind_closed = at >= 1 && at <= pulleys && !dead && wound >= trigger;
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('K'), 0), home_closed ? 0 : 1);
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('K'), 1), wind_closed ? 0 : 1);
}

/* drive both switch pins again (a pin IRQ ignores a raise of its present value, while the
 * firmware's pull-up write sets the pin high behind it): toggle, then set */
static void refresh_switches(void) {
    avr_irq_t *k0 = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('K'), 0);
    avr_irq_t *k1 = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('K'), 1);
    avr_raise_irq(k0, !k0->value);
    avr_raise_irq(k1, !k1->value);
    set_switches();
}

static void on_dir(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)param;
    dir_bits = (int)value;
}

static void step(int m) {
    int neg = (dir_bits >> m) & 1;
    pulses[m] += neg ? -1 : 1;
    world_dirty = 1;
    if (stalled(m)) return; /* pulses, no motion */
    if (m < 4) bend[m] += neg ? -1 : 1;
    else if (m == 4) {
        carriage += neg ? -1 : 1;
        wound = 0;
    } else {
        wind_pos += neg ? -1 : 1;
        wound = neg ? 0 : wound + 1;
        if (dead_any && dead_armed() && !neg && carriage % pitch == 0) {
            dead_mask |= 1u << (carriage / pitch);
            dead_any = 0;
        }
        if (wound == trigger && carriage % pitch == 0 && carriage / pitch < pulleys &&
            !(dead_armed() && (dead_mask >> (carriage / pitch) & 1u))) {
            /* the switch closes: the joint has reached its locked or free end */
            int q = (int)(carriage / pitch), n = pulleys / 2, j, unlock;
            if (paired) { j = q / 2; unlock = q % 2; }
            else { j = q < n ? q : q - n; unlock = q >= n; }
            true_locks[j] = unlock ? 'F' : 'L';
        }
    }
    set_switches();
}

/* PORTA written: each bit that goes 0 -> 1 is a step (tracked here, so that no edge
 * depends on an IRQ's initial value) */
static int porta_last;
static void on_porta(struct avr_irq_t *irq, uint32_t value, void *param) {
    int rise = (int)value & ~porta_last, m;
    (void)irq;
    (void)param;
    porta_last = (int)value;
    for (m = 0; m < 6; m++)
        if (rise & (1 << m)) step(m);
}

/* PORTK written (the firmware sets its pull-ups): the switches drive the pins again */
static void on_portk(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)value;
    (void)param;
    refresh_switches();
}

static void on_encoder_select(struct avr_irq_t *irq, uint32_t value, void *param) {
    int m = (int)((value >> 2) & 3), b = (int)(value & 3), i;
    uint32_t v = (uint32_t)(int32_t)bend[m];
    uint8_t byte = (uint8_t)(v >> (8 * b));
    (void)irq;
    (void)param;
    for (i = 0; i < 8; i++)
        avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('L'), i), (byte >> i) & 1);
}

static void on_marker(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)param;
    if (value) isr_start = avr->cycle;
    else if (isr_start) {
        uint64_t d = avr->cycle - isr_start;
        if (d > isr_max) isr_max = d;
        isr_total += d;
        isr_count++;
        isr_start = 0;
    }
}

/* ---- the line ---- */
static void on_uart_out(struct avr_irq_t *irq, uint32_t value, void *param) {
    unsigned char c = (unsigned char)value;
    (void)irq;
    (void)param;
    if (first_pending && outline_n == 0 && c != '!') {
        uint64_t d = avr->cycle - lf_cycle;
        if (d > first_max) first_max = d;
        first_pending = 0;
    }
    if (outline_n < (int)sizeof outline - 1) outline[outline_n++] = (char)c;
    if (c == '\n') {
        outline[outline_n] = 0;
        if (outline[0] == '!' && (strstr(outline, " DONE ") || strstr(outline, " FAULT "))) {
            if (strstr(outline, " DONE ")) dones_seen++;
            if (stall_op_state == 1 || stall_op_state == 2) stall_op_state = 3; /* it ended */
        }
        if (outline[0] != '!' && strstr(outline, " ACK ") && strstr(outline, " dur_us=")) {
            const char *v = strstr(outline, " ACK ") + 5;
            int motor = !strncmp(v, "HOME", 4) || !strncmp(v, "RAIL", 4) ? 4
                      : !strncmp(v, "WIND", 4) || !strncmp(v, "SLACK", 5) ? 5 : 0;
            uint64_t half = (uint64_t)(atoll(strstr(outline, " dur_us=") + 8) / 2) * 16;
            if (stall_op_state == 0 && stall_op_motor == motor && dones_seen >= stall_op_after) {
                stall_op_state = 1;
                stall_op_at = avr->cycle + half;
            }
            if (silent_state == 0 && silent_after >= 0 && dones_seen >= silent_after) {
                silent_state = 1;
                silent_at = avr->cycle + half;
            }
            ops_started++;
            if (cut_nth > 0 && ops_started == cut_nth) {
                long long dur = atoll(strstr(outline, " dur_us=") + 8);
                cut_at_cycle = avr->cycle + (uint64_t)(dur / 2) * 16;
                if (!cut_at_cycle) cut_at_cycle = 1;
            }
        }
        if (reply_pending && outline[0] != '!') {
            uint64_t d = avr->cycle - lf_cycle;
            if (d > reply_max) reply_max = d;
            reply_pending = 0;
        }
        outline_n = 0;
    }
    if (drop_rate > 0 && urand() < drop_rate) return;
    if (corrupt_rate > 0 && urand() < corrupt_rate) c ^= (unsigned char)(1u << (int)(urand() * 7));
    if (silent_state == 2) return; /* the line is dead */
    if (master_fd >= 0) {
        ssize_t r = write(master_fd, &c, 1);
        (void)r;
    }
}

static void pump_input(void) {
    unsigned char buf[1024];
    ssize_t n = read(master_fd, buf, sizeof buf);
    ssize_t i;
    for (i = 0; i < n && silent_state != 2; i++) {
        unsigned char c = buf[i];
        if (drop_rate > 0 && urand() < drop_rate) continue;
        if (corrupt_rate > 0 && urand() < corrupt_rate)
            c ^= (unsigned char)(1u << (int)(urand() * 7));
        int next = (inq_head + 1) % (int)sizeof inq;
        if (next == inq_tail) break;
        inq[inq_head] = c;
        inq_head = next;
    }
}

static void feed_uart(void) {
    if (inq_tail == inq_head || avr->cycle < next_in_cycle) return;
    unsigned char c = inq[inq_tail];
    inq_tail = (inq_tail + 1) % (int)sizeof inq;
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT), c);
    next_in_cycle = avr->cycle + BYTE_CYCLES;
    if (c == '\n') {
        lf_cycle = avr->cycle;
        reply_pending = 1;
        first_pending = 1;
    }
}

/* ---- the EEPROM and the firmware's record ---- */
static unsigned char ee_saved[4096];

static uint16_t crc16(const unsigned char *p, int n) {
    uint16_t crc = 0xFFFF;
    while (n--) {
        crc ^= (uint16_t)(*p++) << 8;
        for (int i = 0; i < 8; i++) crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
    }
    return crc;
}

static const char *VERBS[] = {"HELLO", "JOB", "HOME", "RAIL", "WIND", "SLACK", "BEND"};

static int nv_valid(const unsigned char *r, int slot) {
    uint16_t c = (uint16_t)(r[NV_SIZE - 2] | (r[NV_SIZE - 1] << 8));
    return c == crc16(r, NV_SIZE - 2) && (r[0] & 1) == slot;
}

static uint32_t u32(const unsigned char *r) { return r[0] | r[1] << 8 | r[2] << 16 | (uint32_t)r[3] << 24; }
static int u16(const unsigned char *r) { return r[0] | r[1] << 8; }

static const unsigned char *nv_newest(const unsigned char ee[2][NV_SIZE]) {
    int a = nv_valid(ee[0], 0), b = nv_valid(ee[1], 1);
    if (a && b) return (int32_t)(u32(ee[0]) - u32(ee[1])) > 0 ? ee[0] : ee[1];
    return a ? ee[0] : b ? ee[1] : NULL;
}

static void check_record(void) {
    unsigned char cur[2][NV_SIZE];
    avr_eeprom_desc_t d;
    int s;
    for (s = 0; s < 2; s++) {
        d.ee = cur[s];
        d.offset = (uint16_t)(NV_SLOT0 + 64 * s);
        d.size = NV_SIZE;
        avr_ioctl(avr, AVR_IOCTL_EEPROM_GET, &d);
    }
    if (memcmp(cur, nv_last, sizeof cur) == 0) return;
    const unsigned char *o = nv_newest((const unsigned char(*)[NV_SIZE])nv_last);
    const unsigned char *n = nv_newest((const unsigned char(*)[NV_SIZE])cur);
    if (n && oplog) {
        int ojob = o ? memcmp(o + 4, n + 4, 17) == 0 : 0;
        int odone = o && ojob ? u16(o + 21) : 0, ndone = u16(n + 21);
        int orun = o ? o[35] : 0xFF, nrun = n[35];
        int nop = u16(n + 38); /* run_op */
        if (nrun != 0xFF && (orun == 0xFF || !o || u16(o + 38) != nop)) {
            fprintf(oplog, "{\"op\": %d, \"verb\": \"%s\", \"event\": \"start\", \"cycle\": %llu}\n",
                    nop, nrun < 7 ? VERBS[nrun] : "?", (unsigned long long)avr->cycle);
            if (cut_op >= 0 && nop == cut_op && !cut_at_cycle)
                cut_at_cycle = avr->cycle + (uint64_t)cut_delay_us * 16;
        }
        if (ndone > odone && nrun == 0xFF)
            fprintf(oplog,
                    "{\"op\": %d, \"verb\": \"%s\", \"event\": \"done\", \"cycle\": %llu, "
                    "\"bend\": [%lld, %lld, %lld, %lld], \"carriage\": %lld}\n",
                    ndone, orun < 7 ? VERBS[orun] : "?", (unsigned long long)avr->cycle, bend[0],
                    bend[1], bend[2], bend[3], carriage);
        if (n[27] != 0 && (!o || o[27] != n[27] || u16(o + 25) != u16(n + 25)))
            fprintf(oplog, "{\"op\": %d, \"event\": \"fault\", \"code\": %d, \"cycle\": %llu}\n",
                    u16(n + 25), n[27], (unsigned long long)avr->cycle);
        fflush(oplog);
    }
    memcpy(nv_last, cur, sizeof cur);
    /* the mechanism first, then the EEPROM: a kill between leaves them consistent */
    save_world();
    {
        avr_eeprom_desc_t all = {.ee = ee_saved, .offset = 0, .size = 4096};
        avr_ioctl(avr, AVR_IOCTL_EEPROM_GET, &all);
        write_atomic("eeprom.bin", ee_saved, 4096);
    }
}

static void load_eeprom(void) {
    char p[1100];
    path_in(p, sizeof p, "eeprom.bin");
    memset(ee_saved, 0xFF, sizeof ee_saved);
    FILE *f = fopen(p, "rb");
    if (f) {
        size_t n = fread(ee_saved, 1, sizeof ee_saved, f);
        (void)n;
        fclose(f);
    }
    avr_eeprom_desc_t all = {.ee = ee_saved, .offset = 0, .size = 4096};
    avr_ioctl(avr, AVR_IOCTL_EEPROM_SET, &all);
    memcpy(nv_last[0], ee_saved + NV_SLOT0, NV_SIZE);
    memcpy(nv_last[1], ee_saved + NV_SLOT0 + 64, NV_SIZE);
}

static void no_sleep(avr_t *a, avr_cycle_count_t howlong) {
    (void)a;
    (void)howlong;
}

static void on_signal(int sig) {
    if (sig == SIGUSR1) want_cut = 1;
    else want_quit = 1;
}

static double wall_s(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + t.tv_nsec * 1e-9;
}

static void write_timing(void) {
    char buf[1024];
    double secs = (double)avr->cycle / F_CPU;
    int n = snprintf(buf, sizeof buf,
                     "{\"cycles\": %llu, \"f_cpu\": %llu, \"frame_to_reply_max_cycles\": %llu, "
                     "\"isr_max_cycles\": %llu, \"isr_count\": %llu, \"isr_total_cycles\": %llu, "
                     "\"isr_load\": %.6f, \"irq_off_max_cycles\": %llu, \"irq_off_max_pc\": %llu, "
                     "\"irq_off_end_pc\": %llu, \"frame_to_first_byte_max_cycles\": %llu, "
                     "\"lag_max_ms\": %.3f, \"pulses\": [%lld, %lld, %lld, %lld, %lld, %lld]}\n",
                     (unsigned long long)avr->cycle, (unsigned long long)F_CPU,
                     (unsigned long long)reply_max, (unsigned long long)isr_max,
                     (unsigned long long)isr_count, (unsigned long long)isr_total,
                     secs > 0 ? (double)isr_total / (double)avr->cycle : 0.0,
                     (unsigned long long)irqoff_max, (unsigned long long)irqoff_max_pc,
                     (unsigned long long)irqoff_end_pc, (unsigned long long)first_max,
                     lag_max_s * 1e3, pulses[0], pulses[1], pulses[2], pulses[3], pulses[4],
                     pulses[5]);
    write_atomic("timing.json", buf, (size_t)n);
}

static void power_up(void) {
    avr_reset(avr);
    porta_last = 0;
    dir_bits = 0;
    booted = 0;
    irqoff_start = 0;
    load_eeprom();
    set_switches();
    inq_head = inq_tail = 0;
    outline_n = 0;
    reply_pending = 0;
    if (stall_op_state == 1 || stall_op_state == 2) stall_op_state = 3; /* the operation is cut */
}

/* "rail|winding|bending[:K]" -> the motor index (rail 4, winding 5, bending 0; -1 when
   unknown), K into *after (0 when absent). */
static int parse_stall(const char *m, long *after) {
    const char *c = strchr(m, ':');
    *after = c ? atol(c + 1) : 0;
    return !strncmp(m, "rail", 4) ? 4 : !strncmp(m, "winding", 7) ? 5
         : !strncmp(m, "bending", 7) ? 0 : -1;
}

int main(int argc, char **argv) {
    elf_firmware_t fw;
    int i;
    const char *elf = NULL;
    memset(&fw, 0, sizeof fw);
    for (i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strncmp(a, "--state=", 8)) snprintf(state_dir, sizeof state_dir, "%s", a + 8);
        else if (!strncmp(a, "--pitch=", 8)) pitch = atoi(a + 8);
        else if (!strncmp(a, "--home=", 7)) home_pulley = atoi(a + 7);
        else if (!strncmp(a, "--trigger=", 10)) trigger = atoi(a + 10);
        else if (!strncmp(a, "--pulleys=", 10)) pulleys = atoi(a + 10);
        else if (!strncmp(a, "--paired=", 9)) paired = atoi(a + 9);
        else if (!strncmp(a, "--dead-after=", 13)) dead_after = atol(a + 13);
        else if (!strncmp(a, "--silent-op=", 12)) silent_after = atol(a + 12);
        else if (!strncmp(a, "--stall-op=", 11)) {
            stall_op_motor = parse_stall(a + 11, &stall_op_after);
            if (stall_op_motor < 0) {
                fprintf(stderr, "rtr-simavr: %s: the motor is rail, winding or bending\n", a);
                return 2;
            }
        }
        else if (!strncmp(a, "--dead-switch=", 14)) {
            const char *q = a + 14;
            if (!strcmp(q, "any")) dead_any = 1;
            else
                while (*q) {
                    int p = atoi(q);
                    if (p >= 1 && p <= 32) dead_mask |= 1u << (p - 1);
                    q = strchr(q, ',');
                    if (!q) break;
                    q++;
                }
        } else if (!strncmp(a, "--cut-nth-op=", 13)) cut_nth = atol(a + 13);
        else if (!strncmp(a, "--oplog=", 8)) snprintf(oplog_path, sizeof oplog_path, "%s", a + 8);
        else if (!strncmp(a, "--stall=", 8)) stall_motor = parse_stall(a + 8, &stall_after); else if (!strncmp(a, "--corrupt=", 10)) corrupt_rate = atof(a + 10);
        else if (!strncmp(a, "--drop=", 7)) drop_rate = atof(a + 7);
        else if (!strncmp(a, "--seed=", 7)) rng = 88172645463325252ULL ^ (uint64_t)atoll(a + 7) * 2654435761ULL;
        else if (!strncmp(a, "--cut-after-start=", 18)) {
            cut_op = atol(a + 18);
            const char *c = strchr(a + 18, ':');
            cut_delay_us = c ? atol(c + 1) : 0;
        } else if (!strcmp(a, "--no-pace")) pace = 0;
        else if (!strncmp(a, "--quit-after-us=", 16)) quit_after_cycles = (uint64_t)atoll(a + 16) * 16;
        else if (a[0] != '-') elf = a;
        else {
            fprintf(stderr, "rtr-simavr: unknown option %s\n", a);
            return 2;
        }
    }
    if (!elf || !state_dir[0]) {
        fprintf(stderr, "usage: rtr-simavr IMAGE.elf --state=DIR [options]\n");
        return 2;
    }
    if (elf_read_firmware(elf, &fw) != 0) {
        fprintf(stderr, "rtr-simavr: cannot read %s\n", elf);
        return 2;
    }
    avr = avr_make_mcu_by_name("atmega2560");
    if (!avr) return 2;
    avr_init(avr);
    avr->frequency = F_CPU;
    avr->sleep = no_sleep;
    avr_load_firmware(avr, &fw);
    avr->log = 0;
    {
        uint32_t f = 0;
        avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &f);
        f &= ~(uint32_t)AVR_UART_FLAG_STDIO;
        avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &f);
    }
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            on_uart_out, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('A'), IOPORT_IRQ_REG_PORT),
                            on_porta, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('K'), IOPORT_IRQ_REG_PORT),
                            on_portk, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('C'), IOPORT_IRQ_REG_PORT),
                            on_dir, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('F'), IOPORT_IRQ_REG_PORT),
                            on_encoder_select, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 7), on_marker, NULL);

    load_world();
    {
        char p[1100];
        path_in(p, sizeof p, "oplog.jsonl");
        oplog = fopen(oplog_path[0] ? oplog_path : p, "a");
    }
    if (openpty(&master_fd, &slave_fd, NULL, NULL, NULL) != 0) {
        perror("openpty");
        return 2;
    }
    {
        struct termios t;
        tcgetattr(slave_fd, &t);
        cfmakeraw(&t);
        tcsetattr(slave_fd, TCSANOW, &t);
        fcntl(master_fd, F_SETFL, fcntl(master_fd, F_GETFL) | O_NONBLOCK);
        const char *name = ttyname(slave_fd);
        char line[300];
        int n = snprintf(line, sizeof line, "%s\n", name);
        write_atomic("pty", line, (size_t)n);
    }
    signal(SIGUSR1, on_signal);
    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);
    signal(SIGPIPE, SIG_IGN);

    power_up();
    double t0 = wall_s();
    uint64_t c0 = 0, next_io = 0, next_rec = 0, next_world = 0;
    for (;;) {
        int st = avr_run(avr);
        if (st == cpu_Done || st == cpu_Crashed) {
            fprintf(stderr, "rtr-simavr: the firmware stopped (state %d) at pc 0x%x\n", st, avr->pc);
            break;
        }
        /* interrupts-off sections */
        if (avr->sreg[S_I]) booted = 1; /* the boot's own code runs before its first sei */
        if (booted && !avr->sreg[S_I] && st != cpu_Sleeping) {
            if (!irqoff_start) {
                irqoff_start = avr->cycle;
                irqoff_start_pc = avr->pc;
            }
        } else if (irqoff_start) {
            uint64_t d = avr->cycle - irqoff_start;
            if (d > irqoff_max) {
                irqoff_max = d;
                irqoff_max_pc = irqoff_start_pc;
                irqoff_end_pc = avr->pc;
            }
            irqoff_start = 0;
        }
        feed_uart();
        if (avr->cycle >= next_rec) {
            next_rec = avr->cycle + 1000;
            check_record();
        }
        if (avr->cycle < next_io) continue;
        next_io = avr->cycle + 8000; /* every 0.5 ms of CPU time */
        pump_input();
        refresh_switches();
        if (world_dirty && avr->cycle >= next_world) {
            next_world = avr->cycle + 160000; /* at most every 10 ms */
            save_world();
        }
        if (stall_op_state == 1 && avr->cycle >= stall_op_at) stall_op_state = 2;
        if (silent_state == 1 && avr->cycle >= silent_at) {
            silent_state = 2;
            inq_head = inq_tail = 0;
        }
        if (cut_at_cycle && avr->cycle >= cut_at_cycle) {
            cut_at_cycle = 0;
            cut_op = -1;
            want_cut = 1;
        }
        if (want_cut) {
            want_cut = 0;
            check_record();
            save_world();
            if (oplog) {
                fprintf(oplog, "{\"op\": 0, \"event\": \"power-loss\", \"cycle\": %llu}\n",
                        (unsigned long long)avr->cycle);
                fflush(oplog);
            }
            power_up();
        }
        if (want_quit || (quit_after_cycles && avr->cycle >= quit_after_cycles)) break;
        if (pace) {
            double sim = (double)(avr->cycle - c0) / F_CPU;
            double wall = wall_s() - t0;
            if (sim > wall + 0.002) {
                struct timespec ts = {0, (long)((sim - wall) * 1e9)};
                nanosleep(&ts, NULL);
            } else if (wall - sim > lag_max_s) {
                lag_max_s = wall - sim;
            }
        }
    }
    check_record();
    save_world();
    write_timing();
    return 0;
}
