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
// If a channel has had no valid pulse for STALE_US (receiver off / out of range)
// nothing is printed, so the studio's failsafe trips after 0.5 s.
//
// Edge times come from timer 1, free-running at F_CPU / 8 (0.5 us a tick at 16 MHz),
// read first thing in the pin-change interrupt. An edge that arrives while any
// interrupt runs is timed late by what is left of it, so there are as few as can be:
// the pin-change one (short), timer 1's 50 Hz frame tick, and no other (timer 0's
// millis() interrupt is off, the line goes out by polling the UART, not by its
// interrupt). A width is printed rounded to the nearest microsecond.

#include <Arduino.h>
#include <avr/sleep.h>

const uint8_t N_CH = 4;
const uint8_t FIRST_PIN = 2;              // D2..D5 = PORTD bits 2..5 = PCINT18..21
const uint8_t CH_MASK = 0b00111100;
const unsigned long FRAME_US = 20000UL;   // print period: 50 Hz, the RC frame rate
const unsigned long STALE_US = 100000UL;  // a channel silent this long -> no output
const uint8_t STALE_FRAMES = STALE_US / FRAME_US;
const uint8_t TICKS_PER_US = F_CPU / 8 / 1000000UL;
const uint16_t FRAME_TICKS = FRAME_US * TICKS_PER_US;
const uint16_t MIN_TICKS = 800 * TICKS_PER_US, MAX_TICKS = 2200 * TICKS_PER_US;  // DESIGN.md §3

volatile uint16_t width_ticks[N_CH];  // the last valid pulse width per channel
volatile uint8_t fresh = 0;           // bit i: channel i had a valid pulse since the last frame
volatile uint8_t frame_due = 0;       // the frame tick has come
uint16_t rise_ticks[N_CH];            // timer 1 at the last rising edge
uint8_t rose = 0;                     // bit i: that rising edge was seen (not a start mid-pulse)
uint8_t last_port = 0;

static inline __attribute__((always_inline)) void edge(uint8_t i, uint8_t port, uint8_t changed,
                                                       uint16_t t) {
  const uint8_t bit = 1 << (FIRST_PIN + i);
  if (!(changed & bit)) return;
  if (port & bit) {
    rise_ticks[i] = t;  // rising edge: the pulse starts
    rose |= bit;
  } else if (rose & bit) {
    const uint16_t w = t - rise_ticks[i];  // falling edge: its width (wraps after 32 ms)
    rose &= ~bit;
    if (w >= MIN_TICKS && w <= MAX_TICKS) {
      width_ticks[i] = w;
      fresh |= 1 << i;
    }
  }
}

ISR(PCINT2_vect) {
  const uint16_t t = TCNT1;  // the edge's time, before anything else
  const uint8_t port = PIND;
  const uint8_t changed = (port ^ last_port) & CH_MASK;
  last_port = port;
  edge(0, port, changed, t);
  edge(1, port, changed, t);
  edge(2, port, changed, t);
  edge(3, port, changed, t);
}

ISR(TIMER1_COMPA_vect) {
  OCR1A += FRAME_TICKS;  // the next tick, 20 ms on (the 16-bit timer wraps with it)
  frame_due = 1;
}

static void put(char c) {  // the byte into the UART, then wait until it takes the next one
  UDR0 = c;
  while (!(UCSR0A & (1 << UDRE0))) {}
}

static void put_uint(uint16_t v) {
  char digits[5];
  uint8_t n = 0;
  do { digits[n++] = '0' + v % 10; v /= 10; } while (v);
  while (n) put(digits[--n]);
}

void setup() {
  Serial.begin(115200);     // 115200 8N1 (its transmit interrupt stays unused)
  for (uint8_t i = 0; i < N_CH; i++) pinMode(FIRST_PIN + i, INPUT);
  TCCR1A = 0;              // timer 1: normal mode (no PWM on D9/D10),
  TCCR1B = (1 << CS11);    // clock / 8, free-running
  OCR1A = TCNT1 + FRAME_TICKS;
  TIFR1 = (1 << OCF1A);
  TIMSK1 = (1 << OCIE1A);  // the 50 Hz frame tick
  TIMSK0 = 0;              // no millis(): its interrupt would delay edges
  last_port = PIND;
  PCMSK2 |= CH_MASK;       // PCINT18..21 (D2..D5)
  PCICR |= (1 << PCIE2);   // enable the port-D pin-change interrupt
  set_sleep_mode(SLEEP_MODE_IDLE);  // the timers, the UART and pin changes keep running
}

void loop() {
  static uint8_t silent[N_CH] = {STALE_FRAMES, STALE_FRAMES, STALE_FRAMES, STALE_FRAMES};
  noInterrupts();
  if (!frame_due) {  // idle until the next interrupt; sei then sleep is one step, no tick lost
    sleep_enable();
    interrupts();
    sleep_cpu();
    sleep_disable();
    return;
  }
  frame_due = 0;
  uint16_t w[N_CH];
  for (uint8_t i = 0; i < N_CH; i++) w[i] = width_ticks[i];  // the interrupt's values, atomically
  const uint8_t f = fresh;
  fresh = 0;
  interrupts();

  bool ok = true;  // frames since each channel's last valid pulse, saturating
  for (uint8_t i = 0; i < N_CH; i++) {
    if (f & (1 << i)) silent[i] = 0;
    else if (silent[i] < STALE_FRAMES) silent[i]++;
    if (silent[i] >= STALE_FRAMES) ok = false;
  }
  if (!ok) return;  // receiver silent: print nothing
  for (uint8_t i = 0; i < N_CH; i++) {
    if (i) put(',');
    put_uint((w[i] + TICKS_PER_US / 2) / TICKS_PER_US);
  }
  put('\n');
}
