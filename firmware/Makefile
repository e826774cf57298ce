# The reference pack firmware. Targets:
#   avr      the ATmega2560 image: $(OUT)/rtr-pack.elf, .hex (and avr-size's figures)
#   native-test   the core's unit tests on the host (gcc)
#   harness  the simavr harness $(HOUT)/rtr-simavr (against Debian's libsimavr)
# OUT holds rtr_config.h (python -m rtrkit.pack.firmware config ROBOT > OUT/rtr_config.h).
OUT ?= ../build/firmware/default
HOUT ?= ../build/firmware
CORE := core/pack.c core/proto.c core/motion.c
HDRS := core/rtr.h core/proto.h $(OUT)/rtr_config.h
AVR_CFLAGS := -std=c99 -mmcu=atmega2560 -DF_CPU=16000000UL -Os -Wall -Wextra -Werror \
	-ffunction-sections -fdata-sections -Wl,--gc-sections -Icore -I$(OUT)
NATIVE_CFLAGS := -std=c99 -O1 -g -Wall -Wextra -Werror -Icore -Iboard -I$(OUT)

.PHONY: avr native-test harness isr-bench
avr: $(OUT)/rtr-pack.elf $(OUT)/rtr-pack.hex

$(OUT)/rtr-pack.elf: $(CORE) board/avr.c $(HDRS)
	avr-gcc $(AVR_CFLAGS) -o $@ $(CORE) board/avr.c -lm
	avr-size --format=avr --mcu=atmega2560 $@ > $(OUT)/size.txt

# a timing build: six motors at top speed from power-up (benchmarks/bench_firmware.py)
$(OUT)/rtr-isr-bench.elf: $(CORE) board/avr.c $(HDRS)
	avr-gcc $(AVR_CFLAGS) -DRTR_ISR_BENCH -o $@ $(CORE) board/avr.c -lm
isr-bench: $(OUT)/rtr-isr-bench.elf

$(OUT)/rtr-pack.hex: $(OUT)/rtr-pack.elf
	avr-objcopy -O ihex -R .eeprom $< $@

$(OUT)/test_core: $(CORE) board/native.c board/native.h test/test_core.c $(HDRS)
	cc $(NATIVE_CFLAGS) -o $@ $(CORE) board/native.c test/test_core.c -lm

native-test: $(OUT)/test_core
	$(OUT)/test_core

$(HOUT)/rtr-simavr: harness/harness.c
	mkdir -p $(HOUT)
	cc -std=gnu99 -O2 -Wall -Wextra -o $@ harness/harness.c -lsimavr -lutil -lm -lpthread
harness: $(HOUT)/rtr-simavr
