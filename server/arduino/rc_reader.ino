// Airship Studio — RC receiver reader (Daskiran 2016, Ch. 5.3.2, Fig. 5.19).
//
// Board: Arduino Pro Mini (ATmega328, 5 V / 16 MHz) or any ATmega328 board (Uno, Nano).
// Measures the PWM pulse width of four RC receiver channels with pin-change
// interrupts and prints one line per RC frame, ~50 Hz, at 115200 baud 8N1:
//
//     ch1,ch2,ch3,ch4\n        e.g. 1500,1500,1000,1500
//
// pulse widths in microseconds, channel 1 first (docs/DESIGN.md §3).
// Wiring (see the README, "Flying with your RC transmitter"):
//     receiver CH1 -> D2, CH2 -> D3, CH3 -> D4, CH4 -> D5, receiver GND -> GND,
//     receiver + -> VCC (5 V).  USB-serial adapter (FTDI) on the Pro Mini's
//     serial header: GND, VCC, TX->RX, RX->TX, DTR (for uploading).
// If a channel sees no pulse for STALE_US (receiver off / out of range) nothing
// is printed, so the studio's failsafe trips after 0.5 s.

#include <Arduino.h>

const uint8_t N_CH = 4;
const uint8_t FIRST_PIN = 2;              // D2..D5 = PORTD bits 2..5 = PCINT18..21
const unsigned long FRAME_US = 20000UL;   // print period: 50 Hz, the RC frame rate
const unsigned long STALE_US = 100000UL;  // a channel silent this long -> no output
const unsigned int MIN_US = 800, MAX_US = 2200;  // a valid pulse (DESIGN.md §3)

volatile unsigned int width_us[N_CH];       // last measured pulse width per channel
volatile unsigned long rise_us[N_CH];       // time of the last rising edge
volatile unsigned long last_pulse_us[N_CH]; // time of the last valid pulse
volatile uint8_t last_port = 0;

ISR(PCINT2_vect) {
  const unsigned long now = micros();
  const uint8_t port = PIND;
  const uint8_t changed = port ^ last_port;
  last_port = port;
  for (uint8_t i = 0; i < N_CH; i++) {
    const uint8_t bit = 1 << (FIRST_PIN + i);
    if (!(changed & bit)) continue;
    if (port & bit) {
      rise_us[i] = now;                      // rising edge: the pulse starts
    } else {
      const unsigned long w = now - rise_us[i];  // falling edge: its width
      if (w >= MIN_US && w <= MAX_US) {
        width_us[i] = (unsigned int)w;
        last_pulse_us[i] = now;
      }
    }
  }
}

void setup() {
  Serial.begin(115200);
  for (uint8_t i = 0; i < N_CH; i++) {
    pinMode(FIRST_PIN + i, INPUT);
    width_us[i] = 0;
    last_pulse_us[i] = 0;
  }
  last_port = PIND;
  PCMSK2 |= 0b00111100;   // PCINT18..21 (D2..D5)
  PCICR |= (1 << PCIE2);  // enable the port-D pin-change interrupt
}

void loop() {
  static unsigned long next_us = micros();
  if ((long)(micros() - next_us) < 0) return;
  next_us += FRAME_US;

  unsigned int w[N_CH];
  unsigned long last[N_CH];
  noInterrupts();  // copy the ISR's values atomically
  for (uint8_t i = 0; i < N_CH; i++) { w[i] = width_us[i]; last[i] = last_pulse_us[i]; }
  interrupts();

  const unsigned long now = micros();
  for (uint8_t i = 0; i < N_CH; i++) {
    if (w[i] == 0 || now - last[i] > STALE_US) return;  // receiver silent: print nothing
  }
  for (uint8_t i = 0; i < N_CH; i++) {
    if (i) Serial.print(',');
    Serial.print(w[i]);
  }
  Serial.print('\n');
}
