/* Step generation: synchronised trapezoids in fixed point, run from the timer interrupt.
 *
 * A move is a Bresenham line over the motors of its mask: the master (largest |delta|)
 * follows a trapezoidal velocity profile held as a Q0.32 fraction of a step per tick
 * (the tick is 1/RTR_TICK_HZ s; top speeds stay below one step per tick), the others step
 * on the master's steps so that all of them start and finish together and each makes
 * exactly its |delta| steps. The profile accelerates by `a` per tick up to `vmax`, and
 * decelerates when the steps left are no more than those the acceleration took, so it
 * is symmetric and ends at rest. Planning (float) is done in the main loop; the interrupt
 * uses 32-bit integer additions only.
 */
#include <math.h>
#include "rtr.h"

#if defined(__AVR__)
#pragma GCC optimize("O2") /* the interrupt's path: speed over size (the rest is -Os) */
#endif

volatile int32_t rtr_pos[RTR_NMOTORS];
rtr_move_t rtr_moves[2];

static uint32_t q32(float x) {
    if (x <= 0.0f) return 0;
    if (x >= 0.99999f) return 0xFFFF0000UL;
    return (uint32_t)(x * 4294967296.0f);
}

float rtr_move_time(float d, float v, float a) {
    if (d < 0) d = -d;
    if (d <= v * v / a) return 2.0f * sqrtf(d / a);
    return d / v + v / a;
}

void rtr_move_start(uint8_t s, const int32_t delta[RTR_NMOTORS], float vmax, float acc,
                    uint8_t stop_on) {
    rtr_move_t m;
    uint8_t i;
    uint32_t total = 0;
    const float hz = (float)RTR_TICK_HZ;
    m.mask = 0;
    m.dirneg = 0;
    for (i = 0; i < RTR_NMOTORS; i++) {
        int32_t d = delta[i];
        uint32_t ad = (uint32_t)(d < 0 ? -d : d);
        m.d[i] = ad;
        if (ad) {
            m.mask |= (uint8_t)(1u << i);
            if (d < 0) m.dirneg |= (uint8_t)(1u << i);
        }
        if (ad > total) total = ad;
    }
    for (i = 0; i < RTR_NMOTORS; i++) m.err[i] = total / 2;
    m.total = total;
    m.done = 0;
    m.nacc = 0;
    m.phase = 0;
    m.by_switch = 0;
    m.stop_on = stop_on;
    m.frac = 0;
    m.vmax = q32(vmax / hz);
    m.a = q32(acc / (hz * hz));
    if (m.a == 0) m.a = 1;
    m.vmin = q32(sqrtf(2.0f * acc) / hz); /* the speed one step of acceleration gives */
    if (m.vmin > m.vmax) m.vmin = m.vmax;
    m.v = 0;
    m.active = total > 0 || stop_on;
    board_irq_off();
    rtr_moves[s] = m;
    board_irq_on();
}

uint8_t rtr_move_active(uint8_t s) {
    uint8_t a;
    board_irq_off();
    a = rtr_moves[s].active;
    board_irq_on();
    return a;
}

void rtr_move_stop(uint8_t s) {
    board_irq_off();
    rtr_moves[s].active = 0;
    board_irq_on();
}

static uint8_t tick_move(rtr_move_t *m) {
    uint32_t left, nf;
    uint8_t steps = 0, i;
    if (!m->active) return 0;
    if (m->stop_on && (m->stop_on == 1 ? board_home_switch() : board_wind_switch())) {
        m->active = 0;
        m->by_switch = 1;
        return 0;
    }
    left = m->total - m->done;
    if (left == 0) {
        m->active = 0;
        return 0;
    }
    if (m->phase == 0) {
        if (left <= m->done) {
            m->phase = 2;
        } else {
            m->v += m->a;
            if (m->v >= m->vmax) {
                m->v = m->vmax;
                m->phase = 1;
                m->nacc = m->done;
            }
        }
    } else if (m->phase == 1 && left <= m->nacc + 1) {
        m->phase = 2;
    }
    if (m->phase == 2) m->v = (m->v > m->vmin + m->a) ? m->v - m->a : m->vmin;
    nf = m->frac + m->v;
    if (nf < m->frac) { /* carry: the master steps */
        uint8_t bit = 1, mask = m->mask;
        m->done++;
        for (i = 0; mask; i++, bit = (uint8_t)(bit << 1)) {
            uint32_t e;
            if (!(mask & bit)) continue;
            mask &= (uint8_t)~bit;
            e = m->err[i] + m->d[i];
            if (e >= m->total) {
                e -= m->total;
                steps |= bit;
                if (m->dirneg & bit) rtr_pos[i]--; else rtr_pos[i]++;
            }
            m->err[i] = e;
        }
        if (m->done == m->total) m->active = 0;
    }
    m->frac = nf;
    return steps;
}

uint8_t rtr_motion_tick(uint8_t *dirneg) {
    uint8_t s = tick_move(&rtr_moves[0]);
    s |= tick_move(&rtr_moves[1]);
    *dirneg = (uint8_t)(rtr_moves[0].dirneg | rtr_moves[1].dirneg);
    return s;
}
