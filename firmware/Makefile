# wheatnav motor-controller firmware (ATmega328P, 16 MHz: Arduino Uno / Nano).
#
#   make                 both steering variants (servo, dc) + the simavr test harness
#   make flash STEERING=dc PORT=/dev/ttyUSB0   upload with avrdude (Arduino bootloader)
#   make clean
#
# Plain avr-libc (no Arduino core). Build options go through CONFIG, e.g.
#   make CONFIG='-DMAX_SPEED_MMPS=800 -DSERVO_US_PER_DEG=-15'
MCU      := atmega328p
F_CPU    := 16000000UL
BUILD    := build
CC_AVR   := avr-gcc
OBJCOPY  := avr-objcopy
SIZE     := avr-size
CONFIG   ?=
SIMAVR_INC := $(shell pkg-config --variable=includedir simavr 2>/dev/null || echo /usr/include)/simavr

AVR_CFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -Os -std=gnu11 -Wall -Wextra -Werror \
	-ffunction-sections -fdata-sections -I$(SIMAVR_INC)/avr -Isrc $(CONFIG)
# The .mmcu section tells simavr the chip; it sits outside flash and is left out of the HEX.
AVR_LDFLAGS := -Wl,--gc-sections -Wl,--undefined=_mmcu,--section-start=.mmcu=0x910000

HOST_CC  ?= cc
HARNESS_CFLAGS := -O2 -Wall -Wextra -std=gnu11 $(shell pkg-config --cflags simavr 2>/dev/null || echo -I/usr/include/simavr)
HARNESS_LIBS := $(shell pkg-config --libs simavr 2>/dev/null || echo -lsimavr) -lelf -lutil -lm

VARIANTS := servo dc
ELFS := $(VARIANTS:%=$(BUILD)/wheatnav-motor-%.elf)
HEXS := $(ELFS:.elf=.hex)
SRCS := src/main.c
HDRS := src/protocol.h

.PHONY: all size clean flash
all: $(ELFS) $(HEXS) $(BUILD)/harness size

$(BUILD):
	mkdir -p $@

$(BUILD)/wheatnav-motor-servo.elf: $(SRCS) $(HDRS) Makefile | $(BUILD)
	$(CC_AVR) $(AVR_CFLAGS) -DSTEER_DC=0 $(SRCS) $(AVR_LDFLAGS) -o $@

$(BUILD)/wheatnav-motor-dc.elf: $(SRCS) $(HDRS) Makefile | $(BUILD)
	$(CC_AVR) $(AVR_CFLAGS) -DSTEER_DC=1 $(SRCS) $(AVR_LDFLAGS) -o $@

%.hex: %.elf
	$(OBJCOPY) -O ihex -R .eeprom -R .mmcu -R .fuse -R .lock $< $@

$(BUILD)/harness: sim/harness.c Makefile | $(BUILD)
	$(HOST_CC) $(HARNESS_CFLAGS) $< -o $@ $(HARNESS_LIBS)

# Flash = .text + .data (what the chip stores), RAM = .data + .bss (static; the stack comes on top).
size: $(ELFS)
	@for e in $(ELFS); do \
	  $(SIZE) -A $$e | awk -v e=$$e '$$1==".text"{t=$$2} $$1==".data"{d=$$2} $$1==".bss"{b=$$2} $$1==".noinit"{n=$$2} \
	    END{printf "%s: flash %d of 32256 bytes (%.1f%%), RAM %d of 2048 bytes (%.1f%%) static\n", e, t+d, (t+d)*100/32256, d+b+n, (d+b+n)*100/2048}'; \
	done

STEERING ?= servo
PORT ?= /dev/ttyUSB0
flash: $(BUILD)/wheatnav-motor-$(STEERING).hex
	avrdude -p $(MCU) -c arduino -P $(PORT) -b 115200 -U flash:w:$<:i

clean:
	rm -rf $(BUILD)
