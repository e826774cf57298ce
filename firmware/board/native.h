#ifndef RTR_NATIVE_H
#define RTR_NATIVE_H
#include "rtr.h"
extern uint32_t native_now;
extern uint8_t native_txbuf[65536];
extern uint32_t native_txn;
extern uint8_t native_home_sw, native_wind_sw;
extern uint8_t native_ee[4096];
extern int32_t native_ee_budget;
extern int32_t native_enc[4];
extern uint8_t native_bend_stall;
void native_run_us(uint32_t us);
#endif
