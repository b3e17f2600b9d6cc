// GET /events?live=true read with fetch rather than EventSource, because EventSource cannot send the
// Authorization header (and a token in the URL would end up in logs). It parses Server-Sent Events itself,
// sends Last-Event-ID on reconnection (the stored events it missed are replayed; live ones are never
// stored and carry no id), and reconnects after a second when the stream ends or fails.

const RECONNECT_S = 1.0;

export class EventStream {
  constructor(api, path, onEvent, onStatus) {
    this.api = api;
    this.path = path;
    this.onEvent = onEvent;
    this.onStatus = onStatus;
    this.lastEventId = null;
    this.controller = null;
    this.running = false;
    this.generation = 0; // a restarted stream's old loop sees a newer generation and ends
  }

  start() {
    if (this.running) return;
    this.running = true;
    this.run();
  }

  stop() {
    this.running = false;
    if (this.controller) this.controller.abort();
  }

  restart() {
    this.stop();
    // The aborted loop ends on its own; a new one starts at once.
    setTimeout(() => this.start(), 0);
  }

  async run() {
    const generation = ++this.generation;
    while (this.running && generation === this.generation) {
      this.controller = new AbortController();
      try {
        this.onStatus("connecting");
        const headers = this.api.headers({ Accept: "text/event-stream" });
        if (this.lastEventId !== null) headers["Last-Event-ID"] = this.lastEventId;
        const response = await fetch(this.path, { headers, signal: this.controller.signal, cache: "no-store" });
        if (generation !== this.generation) return;
        if (response.status === 401) {
          this.running = false;
          this.onStatus("unauthorized");
          return;
        }
        if (!response.ok) throw new Error(`HTTP ${response.status}`);
        this.onStatus("live");
        await this.read(response.body);
        if (this.running && generation === this.generation) this.onStatus("reconnecting");
      } catch (error) {
        if (!this.running || generation !== this.generation) return;
        this.onStatus("error", String(error.message || error));
      }
      await new Promise((resolve) => setTimeout(resolve, RECONNECT_S * 1000));
    }
  }

  async read(body) {
    const reader = body.getReader();
    const decoder = new TextDecoder();
    let buffer = "";
    let frame = { event: "message", data: [], id: null };
    for (;;) {
      const { value, done } = await reader.read();
      if (done) return;
      buffer += decoder.decode(value, { stream: true });
      let newline;
      while ((newline = buffer.indexOf("\n")) >= 0) {
        const line = buffer.slice(0, newline).replace(/\r$/, "");
        buffer = buffer.slice(newline + 1);
        if (line === "") {
          if (frame.data.length) this.dispatch(frame);
          frame = { event: "message", data: [], id: null };
        } else if (!line.startsWith(":")) {
          const colon = line.indexOf(":");
          const field = colon < 0 ? line : line.slice(0, colon);
          const value = colon < 0 ? "" : line.slice(colon + 1).replace(/^ /, "");
          if (field === "event") frame.event = value;
          else if (field === "data") frame.data.push(value);
          else if (field === "id") frame.id = value;
        }
      }
    }
  }

  dispatch(frame) {
    if (frame.id !== null) this.lastEventId = frame.id;
    let envelope;
    try {
      envelope = JSON.parse(frame.data.join("\n"));
    } catch {
      return; // not one of the service's events
    }
    try {
      this.onEvent(frame.event, envelope);
    } catch (error) {
      console.error(`the console failed on a ${frame.event} event`, error); // the stream goes on
    }
  }
}
