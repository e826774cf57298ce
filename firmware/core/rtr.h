/* rtrkit reference pack firmware: the portable core (C99, no malloc).
 *
 * The protocol of docs/protocol.md (framing, CRC-16/CCITT-FALSE, sequence numbers, the
 * 32-reply retransmission window, the field grammar, NAK codes), the operation state machine
 * (HOME RAIL WIND SLACK BEND STATUS POLL ESTOP CLEAR HELLO JOB), events, and the non-volatile
 * record (two EEPROM slots, sequence counter, CRC). The board layer (board/avr.c for the
 * ATmega2560, board/native.c for host tests) provides the functions declared under "board".
 *
 * Robot-specific constants come from rtr_config.h, generated from a robot file by
 * `python -m rtrkit.pack.firmware config ROBOT` (joints, layout, step sizes, speeds, times).
 */
#ifndef RTR_H
#define RTR_H

#include <stdint.h>
#include "rtr_config.h"

#define RTR_VERSION 1
#define RTR_MAX_FRAME 240
#define RTR_WINDOW 32
#define RTR_MAX_JOINTS 7
#define RTR_NMOTORS 6 /* 0..3 bending t1..t4, 4 rail, 5 winding */
#define RTR_M_RAIL 4
#define RTR_M_WIND 5

#if RTR_JOINTS > RTR_MAX_JOINTS || RTR_JOINTS < 1
#error "protocol version 1 carries 1..7 joints"
#endif

/* ---- board (implemented by board/avr.c or board/native.c) ---- */
uint32_t board_now_us(void);                     /* microseconds, wraps at 2^32 */
void board_tx(const uint8_t *p, uint16_t n);     /* write bytes to the line (may block) */
uint8_t board_home_switch(void);                 /* 1 = closed */
uint8_t board_wind_switch(void);                 /* 1 = closed */
void board_ee_read(uint16_t addr, void *dst, uint16_t n);
void board_ee_write(uint16_t addr, const void *src, uint16_t n); /* byte-wise, may be cut */
void board_read_encoders(int32_t steps[4]);      /* absolute encoders of the bending motors */
void board_irq_off(void);
void board_irq_on(void);

/* ---- motion (motion.c): called from the board's timer interrupt at RTR_TICK_HZ ---- */
typedef struct {
    uint8_t active;       /* 1 while moving */
    uint8_t mask;         /* motors of this move */
    uint8_t dirneg;       /* motors moving in the negative direction */
    uint8_t stop_on;      /* 0 none, 1 home switch, 2 winding switch: stop when it closes */
    uint8_t phase;        /* 0 accelerate, 1 cruise, 2 decelerate */
    uint8_t by_switch;    /* the move ended because its switch closed */
    uint32_t total, done, nacc;        /* master steps */
    uint32_t v, a, vmax, vmin, frac;   /* Q0.32 steps per tick (per tick^2 for a) */
    uint32_t d[RTR_NMOTORS];           /* |delta| of each motor */
    uint32_t err[RTR_NMOTORS];         /* Bresenham accumulators */
} rtr_move_t;

extern volatile int32_t rtr_pos[RTR_NMOTORS]; /* motor positions, steps */
extern rtr_move_t rtr_moves[2];               /* 0: bending motors, 1: carriage motors */
/* one interrupt tick: returns the step mask (bit i = motor i steps now); *dirneg the
 * direction bits to set before the pulses */
uint8_t rtr_motion_tick(uint8_t *dirneg);
/* plan a move on slot s: delta steps per motor (0 = not moving), top speed and acceleration
 * in steps/s and steps/s^2 of the master (the motor of the largest |delta|) */
void rtr_move_start(uint8_t s, const int32_t delta[RTR_NMOTORS], float vmax, float acc,
                    uint8_t stop_on);
uint8_t rtr_move_active(uint8_t s);
void rtr_move_stop(uint8_t s);
/* rest-to-rest trapezoid time (s) of d steps at top speed v, acceleration a */
float rtr_move_time(float d, float v, float a);

/* ---- protocol and pack (proto.c, pack.c) ---- */
uint16_t rtr_crc16(const uint8_t *p, uint16_t n);
void rtr_init(void);               /* power-up: NV record, RESET event */
void rtr_rx(uint8_t byte);         /* a byte from the line (main loop, not the ISR) */
void rtr_poll(void);               /* run the operation state machine */

/* statistics for tests and the harness */
extern uint16_t rtr_internal_errors;

#endif
