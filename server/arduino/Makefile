# The RC reader sketch for the ATmega328P at 16 MHz (Uno, Nano, Pro Mini 5 V), built with
# Debian's gcc-avr, avr-libc and arduino-core-avr and the flags the Arduino IDE passes
# (platform.txt of arduino-core-avr), and simboard: the simulated board on libsimavr.
#
#   make                 build/rc_reader.elf, build/rc_reader.hex and build/simboard
#   make flash PORT=/dev/ttyUSB0 [UPLOAD_BAUD=57600]   avrdude onto a real board
#
# Everything lands in build/ (never committed).

ARDUINO_AVR ?= /usr/share/arduino/hardware/arduino/avr
CORE := $(ARDUINO_AVR)/cores/arduino
VARIANT := $(ARDUINO_AVR)/variants/standard
MCU ?= atmega328p
F_CPU ?= 16000000L
BUILD ?= build
#: 115200 for an Uno or Nano (optiboot), 57600 for a Pro Mini 16 MHz (ATmegaBOOT)
UPLOAD_BAUD ?= 115200
PORT ?= /dev/ttyUSB0

CC := avr-gcc
CXX := avr-g++
AR := avr-gcc-ar
OBJCOPY := avr-objcopy
SIZE := avr-size

# Debian's avr-libc lacks DECIMAL_DIG, which the core's WString.cpp needs (<float.h>)
DEFS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -DARDUINO=10807 -DARDUINO_AVR_UNO -DARDUINO_ARCH_AVR \
        -DDECIMAL_DIG=17 -I$(CORE) -I$(VARIANT)
CFLAGS := -c -g -Os -w -std=gnu11 -ffunction-sections -fdata-sections -flto -fno-fat-lto-objects
CXXFLAGS := -c -g -Os -w -std=gnu++11 -fpermissive -fno-exceptions -ffunction-sections \
            -fdata-sections -fno-threadsafe-statics -Wno-error=narrowing -flto
SFLAGS := -c -g -x assembler-with-cpp -flto
LDFLAGS := -w -Os -g -flto -fuse-linker-plugin -Wl,--gc-sections -mmcu=$(MCU)

CORE_SRC := $(wildcard $(CORE)/*.c $(CORE)/*.cpp $(CORE)/*.S)
CORE_OBJ := $(patsubst $(CORE)/%,$(BUILD)/core/%.o,$(CORE_SRC))

# libsimavr-dev's headers; the shared libsimavr brings its own libelf
SIM_CFLAGS := -O2 -Wall -Wextra -I/usr/include/simavr
SIM_LIBS := -lsimavr -lutil

.PHONY: all flash clean
all: $(BUILD)/rc_reader.hex $(BUILD)/simboard

$(BUILD)/core/%.c.o: $(CORE)/%.c
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) $(DEFS) $< -o $@
$(BUILD)/core/%.cpp.o: $(CORE)/%.cpp
	@mkdir -p $(@D)
	$(CXX) $(CXXFLAGS) $(DEFS) $< -o $@
$(BUILD)/core/%.S.o: $(CORE)/%.S
	@mkdir -p $(@D)
	$(CC) $(SFLAGS) $(DEFS) $< -o $@

$(BUILD)/core.a: $(CORE_OBJ)
	rm -f $@
	$(AR) rcs $@ $^

$(BUILD)/rc_reader.o: rc_reader.ino
	@mkdir -p $(@D)
	$(CXX) $(CXXFLAGS) $(DEFS) -x c++ $< -o $@

$(BUILD)/rc_reader.elf: $(BUILD)/rc_reader.o $(BUILD)/core.a
	$(CC) $(LDFLAGS) -o $@ $^ -lm
	$(SIZE) $@

$(BUILD)/rc_reader.hex: $(BUILD)/rc_reader.elf
	$(OBJCOPY) -O ihex -R .eeprom $< $@

$(BUILD)/simboard: simboard.c
	@mkdir -p $(@D)
	cc $(SIM_CFLAGS) $< -o $@ $(SIM_LIBS)

flash: $(BUILD)/rc_reader.hex
	avrdude -p $(MCU) -c arduino -P $(PORT) -b $(UPLOAD_BAUD) -D -U flash:w:$<:i

clean:
	rm -rf $(BUILD)
