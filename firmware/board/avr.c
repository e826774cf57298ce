/* The board layer for an Arduino Mega 2560 (ATmega2560 at 16 MHz).
 *
 * Pins (Arduino numbers in brackets):
 *   STEP  PA0..PA5 [22..27]  motors t1 t2 t3 t4 rail winding (a rising edge is one step)
 *   DIR   PC0..PC5 [37..32]  1 = negative direction
 *   home switch PK0 [A8], winding switch PK1 [A9]: inputs with pull-ups, closed = low
 *   UART0 [0, 1] 115200 8N1 (the USB serial of the Mega)
 *   absolute encoders of the bending motors: byte select PF0..PF3 [A0..A3]
 *     (motor * 4 + byte, little-endian), data PL0..PL7 [49..42]
 *   ISR marker PB7 [13, the LED]: high while the step interrupt runs (timing)
 * Timer 1 (CTC, prescaler 8) interrupts at RTR_TICK_HZ: the step generator and the clock.
 * The UART's receive interrupt fills a 256-byte ring; replies are sent by polling. */
#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <util/atomic.h>
#include "rtr.h"

#define TICK_COUNTS (F_CPU / 8 / RTR_TICK_HZ) /* timer counts of 0.5 us per tick */

static volatile uint32_t ticks;
static volatile uint8_t rxq[256];
static volatile uint8_t rx_head, rx_tail;

ISR(TIMER1_COMPA_vect) {
    uint8_t dir, steps;
    PORTB |= _BV(PB7);
    steps = rtr_motion_tick(&dir);
    PORTC = (uint8_t)(dir & 0x3F);
    ticks++;
    PORTA = (uint8_t)(steps & 0x3F); /* rising edges: the steps of this tick */
    __builtin_avr_delay_cycles(24); /* >= 1.5 us pulse width for the drivers */
    PORTA = 0;
    PORTB &= (uint8_t)~_BV(PB7);
}

ISR(USART0_RX_vect) {
    uint8_t c = UDR0;
    uint8_t next = (uint8_t)(rx_head + 1);
    if (next != rx_tail) { /* a full ring drops the byte: the CRC catches it */
        rxq[rx_head] = c;
        rx_head = next;
    }
}

uint32_t board_now_us(void) {
    uint32_t t;
    uint16_t c;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        t = ticks;
        c = TCNT1;
        if (TIFR1 & _BV(OCF1A)) { /* the tick is pending: count it */
            t++;
            c = TCNT1;
            if (c > TICK_COUNTS / 2) c = 0;
        }
    }
    return t * (1000000UL / RTR_TICK_HZ) + c / 2;
}

void board_tx(const uint8_t *p, uint16_t n) {
    while (n--) {
        while (!(UCSR0A & _BV(UDRE0))) {
        }
        UDR0 = *p++;
    }
}

uint8_t board_home_switch(void) { return !(PINK & _BV(PK0)); }
uint8_t board_wind_switch(void) { return !(PINK & _BV(PK1)); }

void board_ee_read(uint16_t a, void *d, uint16_t n) {
    eeprom_read_block(d, (const void *)(uintptr_t)a, n);
}

void board_ee_write(uint16_t a, const void *s, uint16_t n) {
    const uint8_t *p = s;
    uint16_t i;
    for (i = 0; i < n; i++) eeprom_update_byte((uint8_t *)(uintptr_t)(a + i), p[i]);
}

void board_read_encoders(int32_t s[4]) {
    uint8_t m, b;
    for (m = 0; m < 4; m++) {
        uint32_t v = 0;
        for (b = 0; b < 4; b++) {
            PORTF = (uint8_t)(m * 4 + b);
            __builtin_avr_delay_cycles(4);
            v |= (uint32_t)PINL << (8 * b);
        }
        s[m] = (int32_t)v;
    }
}

void board_irq_off(void) { cli(); }
void board_irq_on(void) { sei(); }

int main(void) {
    DDRA = 0x3F;
    DDRC = 0x3F;
    DDRB = _BV(PB7);
    DDRF = 0x0F;
    DDRK = 0;
    PORTK = _BV(PK0) | _BV(PK1); /* pull-ups */
    DDRL = 0;
    UCSR0A = _BV(U2X0);
    UBRR0 = 16; /* 115200 baud at 16 MHz with U2X (2.1 % fast) */
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    TCCR1A = 0;
    TCCR1B = _BV(WGM12) | _BV(CS11);
    OCR1A = TICK_COUNTS - 1;
    TIMSK1 = _BV(OCIE1A);
    sei();
    rtr_init();
#ifdef RTR_ISR_BENCH
    { /* the interrupt's load: all six motors at their top speed (a timing build only) */
        const int32_t bend[RTR_NMOTORS] = {1000000L, 1000000L, 1000000L, 1000000L, 0, 0};
        const int32_t cart[RTR_NMOTORS] = {0, 0, 0, 0, 1000000L, 1000000L};
        rtr_move_start(0, bend, RTR_BEND_VMAX, RTR_BEND_ACC, 0);
        rtr_move_start(1, cart, RTR_RAIL_VMAX, RTR_RAIL_ACC, 0);
    }
#endif
    set_sleep_mode(SLEEP_MODE_IDLE);
    for (;;) {
        uint8_t any = 0;
        while (rx_tail != rx_head) {
            uint8_t c = rxq[rx_tail];
            rx_tail = (uint8_t)(rx_tail + 1);
            rtr_rx(c);
            any = 1;
        }
        rtr_poll();
        cli();
        if (!any && rx_tail == rx_head) {
            sleep_enable();
            sei();
            sleep_cpu(); /* until the next tick or byte */
            sleep_disable();
        } else {
            sei();
        }
    }
}
