/* Unit tests of the firmware core on the host (board/native.c). Exit status 0 when all
 * pass; each failure prints one line. Run by tests/test_firmware.py (make -C firmware
 * native-test). The protocol's conformance is tested over the pty against the simavr-run
 * image (tests/test_firmware_conformance.py); these check the pieces fast. */
#include <stdio.h>
#include <string.h>
#include "native.h"

static int failures;
#define CHECK(cond, ...)                                      \
    do {                                                      \
        if (!(cond)) {                                        \
            failures++;                                       \
            printf("FAIL %s:%d: ", __FILE__, __LINE__);       \
            printf(__VA_ARGS__);                              \
            printf("\n");                                     \
        }                                                     \
    } while (0)

static void feed(const char *text) {
    char line[300];
    uint16_t c = rtr_crc16((const uint8_t *)text, (uint16_t)strlen(text));
    int i, n = snprintf(line, sizeof line, "%s*%04X\n", text, c);
    for (i = 0; i < n; i++) rtr_rx((uint8_t)line[i]);
}

static void feed_raw(const char *raw) {
    while (*raw) rtr_rx((uint8_t)*raw++);
}

/* the last line written */
static const char *last_line(void) {
    static char buf[300];
    uint32_t end = native_txn, start;
    if (end == 0) return "";
    start = end - 1;
    while (start > 0 && native_txbuf[start - 1] != '\n') start--;
    memcpy(buf, native_txbuf + start, end - start);
    buf[end - start] = 0;
    return buf;
}

static int contains(const char *s) {
    native_txbuf[native_txn] = 0;
    return strstr((const char *)native_txbuf, s) != NULL;
}

static void reboot(void) {
    native_txn = 0;
    rtr_init();
}

static void fresh(void) {
    memset(native_ee, 0xFF, sizeof native_ee);
    memset(native_enc, 0, sizeof native_enc);
    native_bend_stall = 0;
    native_ee_budget = -1;
    native_home_sw = 1;
    native_wind_sw = 0;
    native_now = 0;
    reboot();
}

static void test_crc(void) {
    CHECK(rtr_crc16((const uint8_t *)"123456789", 9) == 0x29B1, "check value 0x29B1");
}

static void test_worked_example(void) {
    fresh();
    CHECK(strcmp(last_line(), "!1 RESET cause=BOOT fault_op=0*") > 0, "boot RESET");
    CHECK(strncmp(last_line(), "!1 RESET cause=BOOT fault_op=0*", 31) == 0, "%s", last_line());
    feed("4 HELLO ver=1 joints=6 pulleys=12");
    CHECK(strncmp(last_line(), "4 ACK HELLO ver=1 joints=6 pulleys=12 layout=paired job=- "
                  "op_done=0 op_run=0 state=idle*", 85) == 0, "%s", last_line());
    feed("5 JOB id=demo");
    feed("6 HOME op=1");
    native_run_us(20000);
    CHECK(contains("!2 DONE op=1 of=HOME"), "HOME done");
    native_txn = 0;
    feed_raw("7 RAIL op=2 p=2*1F3F\n");
    CHECK(strcmp(last_line(), "7 ACK RAIL op=2 dur_us=250000*A95A\n") == 0, "%s", last_line());
    native_run_us(300000);
    CHECK(strcmp(last_line(), "!3 DONE op=2 of=RAIL dur_us=250000 rail=2 locks=LLLLLL t1_nm=0 "
                  "t2_nm=0 t3_nm=0 t4_nm=0*07B9\n") == 0, "%s", last_line());
    CHECK(rtr_pos[RTR_M_RAIL] == RTR_RAIL_STEPS_PER_PITCH, "rail at pulley 2 in steps");
    /* a retransmission: the same bytes, nothing run */
    native_txn = 0;
    feed_raw("7 RAIL op=2 p=2*1F3F\n");
    CHECK(strcmp(last_line(), "7 ACK RAIL op=2 dur_us=250000*A95A\n") == 0, "%s", last_line());
    native_run_us(300000);
    CHECK(!contains("DONE"), "a retransmission runs nothing");
}

static void test_naks(void) {
    fresh();
    feed("3 STATUS");
    CHECK(strncmp(last_line(), "3 NAK NOSESSION*", 16) == 0, "%s", last_line());
    feed("0 HELLO ver=1 joints=6 pulleys=12");
    CHECK(strncmp(last_line(), "0 NAK SEQ expected=1*", 21) == 0, "%s", last_line());
    feed("9 HELLO ver=2 joints=1");
    CHECK(strncmp(last_line(), "9 NAK VERSION have=1*", 21) == 0, "%s", last_line());
    feed("9 HELLO ver=1 joints=6 pulleys=13");
    CHECK(strncmp(last_line(), "9 NAK GEOMETRY joints=6 pulleys=12*", 35) == 0, "%s",
          last_line());
    feed("9 HELLO ver=1 joints=6 pulleys=12");
    feed("10 RAIL op=2 p=2 p=999");
    CHECK(strncmp(last_line(), "10 NAK ARGS field=p why=duplicate valid=once*", 45) == 0, "%s",
          last_line());
    feed("11 RAIL op=02 p=2");
    CHECK(strncmp(last_line(), "11 NAK ARGS field=op why=format valid=0..65535*", 47) == 0,
          "%s", last_line());
    feed("12 WIND op=1 p=1 limit_nm=5");
    CHECK(strncmp(last_line(), "12 NAK ARGS field=timeout_ms why=missing valid=1..600000*",
                  57) == 0, "%s", last_line());
    feed("13 BEND op=1 t1_nm=200000001 t2_nm=0 t3_nm=0 t4_nm=0 dur_us=0");
    CHECK(strncmp(last_line(), "13 NAK ARGS field=t1_nm why=range valid=-200000000..200000000*",
                  62) == 0, "%s", last_line());
    feed("14 HOME op=1 x=1");
    CHECK(strncmp(last_line(), "14 NAK ARGS field=x why=unknown valid=op*", 41) == 0, "%s",
          last_line());
    feed("15 HOME WORD op=1");
    CHECK(strncmp(last_line(), "15 NAK ARGS field=WORD why=word valid=none*", 43) == 0, "%s",
          last_line());
    feed("16 HOME op=1");
    CHECK(strncmp(last_line(), "16 NAK NOJOB*", 13) == 0, "%s", last_line());
    feed("17 SIMSTATE");
    CHECK(strncmp(last_line(), "17 NAK UNKNOWN*", 15) == 0, "%s", last_line());
    feed("19 POLL");
    CHECK(strncmp(last_line(), "19 NAK SEQ expected=18*", 23) == 0, "%s", last_line());
    feed("18 JOB id=-x");
    CHECK(strncmp(last_line(), "18 NAK ARGS field=id why=format valid=[A-Za-z0-9][A-Za-z0-9_-]"
                  "{0,15}*", 69) == 0, "%s", last_line());
    native_txn = 0;
    feed_raw("19 POLL*0000\n");
    CHECK(strncmp(last_line(), "0 NAK CRC*", 10) == 0, "%s", last_line());
    native_txn = 0;
    feed_raw("\n\r\n");
    CHECK(native_txn == 0, "empty lines get no answer");
    {
        int i;
        for (i = 0; i < 300; i++) rtr_rx('A');
        rtr_rx('\n');
        CHECK(strncmp(last_line(), "0 NAK CRC*", 10) == 0, "overlong: %s", last_line());
    }
}

/* a dwell: BEND with every delta 0 and dur_us > 0 holds for dur_us */
static void test_dwell(void) {
    fresh();
    feed("1 HELLO ver=1 joints=6 pulleys=12");
    feed("2 JOB id=d");
    feed("3 BEND op=1 t1_nm=0 t2_nm=0 t3_nm=0 t4_nm=0 dur_us=300000");
    CHECK(strncmp(last_line(), "3 ACK BEND op=1 dur_us=300000*", 30) == 0, "%s", last_line());
    native_txn = 0;
    native_run_us(290000);
    CHECK(!contains("DONE"), "the dwell holds");
    native_run_us(20000);
    CHECK(contains("DONE op=1 of=BEND dur_us=300000"), "the dwell ends");
}

/* a BEND: every motor makes exactly its steps, all finish together */
static void test_bend_steps(void) {
    int32_t want[4];
    int i;
    fresh();
    feed("1 HELLO ver=1 joints=6 pulleys=12");
    feed("2 JOB id=b");
    feed("3 BEND op=1 t1_nm=-455310 t2_nm=2889254 t3_nm=1216972 t4_nm=1216972 dur_us=0");
    native_run_us(2000000);
    want[0] = (int32_t)(-455310 * 1e-9 * RTR_BEND_STEPS_PER_M - 0.5);
    want[1] = (int32_t)(2889254 * 1e-9 * RTR_BEND_STEPS_PER_M + 0.5);
    want[2] = want[3] = (int32_t)(1216972 * 1e-9 * RTR_BEND_STEPS_PER_M + 0.5);
    for (i = 0; i < 4; i++) CHECK(rtr_pos[i] == want[i], "motor %d at %d, want %d", i,
                                  (int)rtr_pos[i], (int)want[i]);
    CHECK(contains("DONE op=1 of=BEND"), "BEND done");
}

/* the non-volatile record: a power cut after any number of EEPROM bytes of a write leaves
 * the old record or the new one, never a torn one */
static void test_torn_writes(void) {
    int k, olds = 0, news = 0;
    for (k = 0; k <= 80; k++) {
        fresh();
        feed("1 HELLO ver=1 joints=6 pulleys=12");
        feed("2 JOB id=J1");
        feed("3 HOME op=1");
        native_run_us(10000);
        native_ee_budget = k;
        feed("4 JOB id=J2");
        native_ee_budget = -1;
        reboot();
        feed("5 HELLO ver=1 joints=6 pulleys=12");
        if (strstr(last_line(), "job=J1 op_done=1 op_run=0")) olds++;
        else if (strstr(last_line(), "job=J2 op_done=0 op_run=0")) news++;
        else CHECK(0, "cut after %d bytes: %s", k, last_line());
    }
    CHECK(olds > 0 && news > 0, "both outcomes seen (%d old, %d new)", olds, news);
}

/* a power cut during a WIND before its switch: the joint ? and fault POWER at the boot */
static void test_power_during_wind(void) {
    fresh();
    feed("1 HELLO ver=1 joints=6 pulleys=12");
    feed("2 JOB id=w");
    feed("3 HOME op=1");
    native_run_us(10000);
    feed("4 WIND op=2 p=1 limit_nm=4000000 timeout_ms=2000");
    native_run_us(150000);
    reboot();
    CHECK(strncmp(last_line(), "!1 RESET cause=POWER fault_op=2*", 32) == 0, "%s", last_line());
    feed("5 HELLO ver=1 joints=6 pulleys=12");
    feed("6 STATUS");
    CHECK(strstr(last_line(), "state=fault") && strstr(last_line(), "locks=?LLLLL") &&
              strstr(last_line(), "fault=POWER fault_op=2") && strstr(last_line(), "rail=0"),
          "%s", last_line());
}

/* WIND: the switch closes after the trigger travel; a dead switch ends in NOSWITCH */
static void test_wind(void) {
    uint32_t t;
    fresh();
    feed("1 HELLO ver=1 joints=6 pulleys=12");
    feed("2 JOB id=w");
    feed("3 HOME op=1");
    native_run_us(10000);
    feed("4 RAIL op=2 p=2");
    native_run_us(400000);
    feed("5 WIND op=3 p=2 limit_nm=4000000 timeout_ms=2000");
    for (t = 0; t < 1000000; t += 100) {
        native_wind_sw = rtr_pos[RTR_M_WIND] >= RTR_TRIGGER_STEPS;
        native_run_us(100);
    }
    CHECK(contains("SWITCH p=2 joint=1"), "switch event");
    CHECK(contains("DONE op=3 of=WIND") && contains("locks=FLLLLL"), "unlocked");
    native_wind_sw = 0;
    native_txn = 0;
    feed("6 WIND op=4 p=2 limit_nm=4000000 timeout_ms=2000");
    native_run_us(1500000);
    CHECK(contains("FAULT op=4 code=NOSWITCH p=2 travel_nm="), "no switch: %s", (const char *)native_txbuf);
    feed("7 STATUS");
    CHECK(strstr(last_line(), "locks=?LLLLL") != NULL, "%s", last_line());
    /* the switch did not close: the carriage may be short of its pulley, the rail unknown */
    CHECK(strstr(last_line(), " rail=0 ") != NULL, "%s", last_line());
}

/* a bending motor that stalls (pulses, its encoder still): FAULT STALL motor=bending, the
 * motors where the encoders say, the operation not done */
static void test_bend_stall(void) {
    int32_t want;
    fresh();
    feed("1 HELLO ver=1 joints=6 pulleys=12");
    feed("2 JOB id=s");
    feed("3 BEND op=1 t1_nm=2889254 t2_nm=0 t3_nm=0 t4_nm=0 dur_us=0");
    native_run_us(100000);
    CHECK(!contains("FAULT"), "no stall while the encoders follow");
    native_bend_stall = 1;
    want = native_enc[0];
    native_run_us(100000);
    CHECK(contains("FAULT op=1 code=STALL motor=bending*"), "%s", (const char *)native_txbuf);
    CHECK(rtr_pos[0] == want && !contains("DONE op=1"), "at %d, want %d", (int)rtr_pos[0],
          (int)want);
    feed("4 STATUS");
    CHECK(strstr(last_line(), " op_done=0 op_run=1 ") != NULL &&
              strstr(last_line(), " fault=STALL fault_op=1 ") != NULL,
          "%s", last_line());
}

int main(void) {
    test_crc();
    test_worked_example();
    test_naks();
    test_dwell();
    test_bend_steps();
    test_torn_writes();
    test_power_during_wind();
    test_wind();
    test_bend_stall();
    if (failures) printf("%d failures\n", failures);
    else printf("all firmware core tests passed\n");
    return failures != 0;
}
