/* The native board: the core on the host (gcc), for fast unit tests. Time, the line, the
 * switches, the EEPROM (with a power cut after N bytes) and the encoders are variables the
 * test drives; native_run_us() runs the timer interrupt's ticks (the bending motors'
 * encoders follow their steps unless native_bend_stall). */
#include <string.h>
#include "native.h"

uint32_t native_now;
uint8_t native_txbuf[65536];
uint32_t native_txn;
uint8_t native_home_sw, native_wind_sw;
uint8_t native_ee[4096];
int32_t native_ee_budget = -1; /* bytes the EEPROM may still write; -1 = no cut */
int32_t native_enc[4];
uint8_t native_bend_stall; /* 1: the bending motors' pulses move nothing (their encoders stay) */

uint32_t board_now_us(void) { return native_now; }
void board_tx(const uint8_t *p, uint16_t n) {
    if (native_txn + n < sizeof native_txbuf) {
        memcpy(native_txbuf + native_txn, p, n);
        native_txn += n;
    }
}
uint8_t board_home_switch(void) { return native_home_sw; }
uint8_t board_wind_switch(void) { return native_wind_sw; }
void board_ee_read(uint16_t a, void *d, uint16_t n) { memcpy(d, native_ee + a, n); }
void board_ee_write(uint16_t a, const void *s, uint16_t n) {
    const uint8_t *p = s;
    uint16_t i;
    for (i = 0; i < n; i++) {
        if (native_ee_budget == 0) return; /* the power is gone */
        if (native_ee_budget > 0) native_ee_budget--;
        native_ee[a + i] = p[i];
    }
}
void board_read_encoders(int32_t s[4]) { memcpy(s, native_enc, sizeof native_enc); }
void board_irq_off(void) {}
void board_irq_on(void) {}

void native_run_us(uint32_t us) {
    uint32_t t;
    for (t = 0; t < us; t += 1000000u / RTR_TICK_HZ) {
        uint8_t dir;
        uint8_t mask = rtr_motion_tick(&dir), i;
        for (i = 0; i < 4; i++) /* the mechanism: the encoders follow the steps */
            if ((mask >> i & 1u) && !native_bend_stall) native_enc[i] += (dir >> i & 1u) ? -1 : 1;
        native_now += 1000000u / RTR_TICK_HZ;
        rtr_poll();
    }
}
